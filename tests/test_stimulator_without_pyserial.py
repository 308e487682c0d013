"""``stimulate`` without pyserial (a plain install, no ``stimulator`` extra): the serial port is the only part that
needs it, and asking for one says how to install it (exit 2), with nothing written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from _stimulator_support import write_program, write_subject
from typer.testing import CliRunner

from fesgait.cli.app import app
from fesgait.errors import ExitCode

runner = CliRunner()


def _exported(tmp_path: Path) -> Path:
    out = tmp_path / "session.json"
    res = runner.invoke(app, ["export", str(write_program(tmp_path)), str(write_subject(tmp_path)), "--device",
                              "p24", "-o", str(out)])
    assert res.exit_code == ExitCode.OK, res.output
    return out


def test_a_port_without_pyserial_is_exit_2_saying_how_to_install_it(tmp_path: Path,
                                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    session = _exported(tmp_path)
    monkeypatch.setitem(sys.modules, "serial", None)  # `import serial` now fails as it does without the package
    res = runner.invoke(app, ["stimulate", str(session), "--port", str(tmp_path / "ttyUSB0")])
    assert res.exit_code == ExitCode.BAD_INPUT, res.output
    assert "pip install 'fesgait[stimulator]'" in " ".join(res.output.split())
    assert not (tmp_path / "session.log.json").exists()


def test_the_dry_run_works_without_pyserial(tmp_path: Path) -> None:
    session = _exported(tmp_path)
    code = ("import sys; sys.modules['serial'] = None\n"
            "from fesgait.cli.app import main\n"
            f"sys.argv = ['fesgait', 'stimulate', {str(session)!r}, '--dry-run', '--strides', '1']\n"
            "main()\n")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "stopped after 1 stride: 1 stride played (dry run)" in " ".join(run.stdout.split())
