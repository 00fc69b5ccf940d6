"""``mtbctl reproduce``: the thesis-vs-mtbctl report and its JSON."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from mtbctl.cli import app
from mtbctl.commands.reproduce import interpretation_notes

runner = CliRunner()


def test_reproduce_writes_report_json_and_notes(tmp_path):
    out = tmp_path / "rep"
    res = runner.invoke(app, ["reproduce", "--out", str(out), "--section", "fig4_1",
                              "--section", "lever4", "--resolution", "0.3", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert set(data["sections"]) == {"fig4_1", "lever4"}
    text = (out / "thesis-vs-mtbctl.md").read_text()
    assert text.startswith("# Thesis vs mtbctl")
    assert "## Interpretation notes" in text and "printed" in text
    stored = json.loads((out / "comparisons.json").read_text())
    assert stored["comparisons"] == data["comparisons"]
    # Fig. 4.1 is reproduced; the lever model's 8 Hz mode is a documented deviation.
    by_q = {c["quantity"]: c for c in data["comparisons"]}
    assert by_q["complex pair frequency (Hz)"]["verdict"] == "reproduced"
    assert "NOT reproduced" in by_q["asym1 (8 Hz frame mode) stable"]["verdict"]


def test_interpretation_notes_ship_with_the_package():
    notes = interpretation_notes()
    for key in ("2·ω0·D", "R_m,fe = R_m,0", "F_B = F_R − m_MG·a·α̈", "0.62", "κ"):
        assert key in notes


def test_reproduce_rejects_bad_input(tmp_path):
    res = runner.invoke(app, ["reproduce", "--out", str(tmp_path), "--section", "nope"])
    assert res.exit_code != 0
    res = runner.invoke(app, ["reproduce", "--out", str(tmp_path), "--resolution", "0"])
    assert res.exit_code != 0
    assert not (tmp_path / "thesis-vs-mtbctl.md").exists()
