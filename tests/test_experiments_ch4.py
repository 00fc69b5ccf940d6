"""Every chapter-4 experiment script runs on its own, writes PNG + CSV and reproduces
its thesis checks (exit status = number of checks not reproduced)."""

from __future__ import annotations

import pytest

from experiments.ch4._run import run_section


@pytest.mark.parametrize("key", ["fig4_1", "fig4_2", "fig4_3", "fig4_4", "fig4_14", "fig4_16"])
def test_experiment_script(key, tmp_path, capsys):
    failed = run_section(key, ["--out", str(tmp_path), "--resolution", "0.15"])
    out = capsys.readouterr().out
    assert failed == 0, out
    assert "thesis" in out
    assert list(tmp_path.glob(f"{key}*.png")) and list(tmp_path.glob(f"{key}*.csv"))
