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


def test_modes_wide_keeps_one_row_per_mode():
    narrow = runner.invoke(app, ["modes"], env={"COLUMNS": "80"})
    wide = runner.invoke(app, ["modes", "--wide"], env={"COLUMNS": "80"})
    assert narrow.exit_code == 0 and wide.exit_code == 0
    assert sum("asym2" in line for line in wide.output.splitlines()) == 1
