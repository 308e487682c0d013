"""Settings: one precedence (flag, then config file, then default) and no unknown keys."""

from __future__ import annotations

from pathlib import Path

import pytest
from _support import ROOT

from fesgait.config.settings import Settings, load_settings
from fesgait.errors import InputError


def test_shipped_default_config_lists_the_defaults() -> None:
    assert load_settings(ROOT / "configs" / "default.yaml") == Settings()


def test_flag_beats_config_beats_default(tmp_path: Path) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text("solver:\n  method: clip\n  lambda_1: 0.5\nsignals:\n  cutoff_freq_hz: 6\n")
    s = load_settings(cfg, {"solver.lambda_1": 0.25, "solver.lambda_2": None})
    assert s.solver.method == "clip"          # from the file
    assert s.solver.lambda_1 == 0.25          # the flag wins over the file
    assert s.solver.lambda_2 == 1.0           # flag not given, file silent: default
    assert s.signals.cutoff_freq_hz == 6.0


@pytest.mark.parametrize("text", ["solver:\n  metod: clip\n", "solvers:\n  method: clip\n",
                                  "solver:\n  method: exactly\n", "signals:\n  cutoff_freq_hz: -1\n"])
def test_unknown_or_invalid_keys_are_errors(tmp_path: Path, text: str) -> None:
    cfg = tmp_path / "c.yaml"
    cfg.write_text(text)
    with pytest.raises(InputError) as info:
        load_settings(cfg)
    assert str(cfg) in info.value.format()


def test_clip_with_zero_lambda_is_refused() -> None:
    with pytest.raises(InputError, match="lambda"):
        load_settings(None, {"solver.method": "clip", "solver.lambda_2": 0.0})


def test_method_choices_match_the_controllers() -> None:
    from typing import get_args

    from fesgait.config.settings import SolverSettings
    from fesgait.control.methods import METHODS

    assert set(get_args(SolverSettings.model_fields["method"].annotation)) == set(METHODS)
