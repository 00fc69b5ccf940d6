"""The command tables fit 80 columns, name their units and show numbers whole."""

from __future__ import annotations

import re

import pytest
from typer.testing import CliRunner

from mtbctl.cli import app

runner = CliRunner()


@pytest.mark.parametrize(("args", "headers"), [
    (["simulate", "--t-end", "0.5"], ["mean", "half p-p", "unit", "rad/s"]),
    (["contacts"], ["contact", "state", "F_N (N)"]),
    (["modes"], ["f (Hz)", "Re (1/s)", "Im", "asym2"]),
    (["study", "analyses"], ["analysis", "options", "description"]),
])
def test_table_fits_80_columns_with_units(args, headers):
    res = runner.invoke(app, args, env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert max(len(line) for line in lines) <= 80, res.output
    text = " ".join(" ".join(re.sub(r"[│┃|]", " ", line) for line in lines).split())
    for h in headers:
        assert h in text, (h, res.output)
    assert "…" not in res.output  # nothing cut off


def test_wide_keeps_the_plain_layout():
    res = runner.invoke(app, ["simulate", "--t-end", "0.5", "--wide"], env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    # one row per signal, all columns side by side (never transposed with --wide)
    assert sum(line.lstrip("│ ").startswith("alpha ") for line in res.output.splitlines()) == 1
    assert "half p-p" in " ".join(res.output.split())


@pytest.mark.parametrize("args", [
    ["eig", "--model", "double-series"],
    ["boundary", "--param", "v", "--range", "1", "30", "--n-scan", "21"],
    ["rootlocus", "--param", "v", "--range", "1", "30", "--n", "11"],
    ["map", "--x", "v", "--x-range", "1", "30", "--y", "C_rot", "--y-range", "1", "3",
     "--nx", "5", "--ny", "4"],
    ["design", "lqr"],
    ["design", "lqg"],
])
def test_analysis_and_design_tables_fit_80_columns(args):
    """The analysis and design commands' own tables: within 80 columns, nothing cut."""
    res = runner.invoke(app, args, env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    assert max(len(line) for line in res.output.splitlines()) <= 80, res.output
    assert "…" not in res.output
