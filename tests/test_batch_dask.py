"""fesgait batch on a real Dask cluster: a scheduler and workers started as separate processes on localhost.

No mock: ``dask scheduler`` and ``dask worker`` run as subprocesses (free ports picked by the scheduler itself and
read back from its scheduler file), the plan goes through ``fesgait batch --scheduler``, and the results must
equal the serial run's bit for bit.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_batch import assert_same_results, by_pair, make_study, summary
from typer.testing import CliRunner

from fesgait.batch.executors import SerialExecutor
from fesgait.batch.runner import run_batch
from fesgait.cli.app import app
from fesgait.config.plan import load_plan
from fesgait.errors import ExitCode

distributed = pytest.importorskip(
    "distributed", reason="Dask distributed is not installed (pip install 'fesgait[dask]'): the Dask executor "
                          "cannot be tested")

runner = CliRunner()
WORKERS = 2
STARTUP_TIMEOUT_S = 60.0


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=15)


@pytest.fixture(scope="module")
def scheduler_address(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """Address of a local Dask scheduler with two single-threaded worker processes; all stopped afterwards."""
    folder = tmp_path_factory.mktemp("dask")
    scheduler_file = folder / "scheduler.json"
    dask = [sys.executable, "-m", "dask"]
    procs: list[subprocess.Popen[bytes]] = []
    logs = []
    try:
        for name, args in (
            ("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                           "--scheduler-file", str(scheduler_file)]),
            ("worker", ["worker", "--scheduler-file", str(scheduler_file), "--host", "127.0.0.1",
                        "--nworkers", str(WORKERS), "--nthreads", "1", "--no-dashboard",
                        "--local-directory", str(folder / "workers")]),
        ):
            log = open(folder / f"{name}.log", "wb")  # closed in the finally
            logs.append(log)
            procs.append(subprocess.Popen(dask + args, cwd=folder, stdout=log, stderr=subprocess.STDOUT))
            if name == "scheduler":
                deadline = time.monotonic() + STARTUP_TIMEOUT_S
                while not scheduler_file.exists():
                    assert procs[0].poll() is None, (folder / "scheduler.log").read_text()
                    assert time.monotonic() < deadline, "the Dask scheduler did not start"
                    time.sleep(0.05)
                time.sleep(0.1)  # the file is written in one go, but let the writer close it
        address = json.loads(scheduler_file.read_text())["address"]
        with distributed.Client(address, timeout=STARTUP_TIMEOUT_S, set_as_default=False) as client:
            client.wait_for_workers(WORKERS, timeout=STARTUP_TIMEOUT_S)
        yield address
    finally:
        for proc in reversed(procs):  # workers first, then the scheduler
            _stop(proc)
        for log in logs:
            log.close()


def test_a_plan_on_a_dask_cluster_gives_the_serial_results(tmp_path: Path, scheduler_address: str) -> None:
    plan_file = make_study(tmp_path)  # 3 subjects x 3 trajectories, one of each broken
    serial = run_batch(load_plan(plan_file), tmp_path / "serial", SerialExecutor())
    res = runner.invoke(app, ["batch", str(plan_file), "-o", str(tmp_path / "dask"), "--scheduler",
                              scheduler_address, "--no-progress"])
    assert res.exit_code == ExitCode.PARTIAL_FAILURE, res.output
    assert serial.count("ok") == 4 and sorted(by_pair(summary(tmp_path / "dask")).values()) == ["failed"] * 5 + [
        "ok"] * 4
    assert_same_results(tmp_path / "serial", tmp_path / "dask")
    # resuming on the cluster goes by the same provenance
    res = runner.invoke(app, ["batch", str(plan_file), "-o", str(tmp_path / "dask"), "--scheduler",
                              scheduler_address, "--no-progress"])
    assert "4 up to date" in res.output and res.exit_code == ExitCode.PARTIAL_FAILURE


def test_an_unreachable_scheduler_is_a_bad_input(tmp_path: Path) -> None:
    from fesgait.batch.dask_executor import DaskExecutor
    from fesgait.errors import InputError

    with pytest.raises(InputError, match="cannot connect to the Dask scheduler"), \
            DaskExecutor("tcp://127.0.0.1:9", connect_timeout_s=0.5):
        pass
