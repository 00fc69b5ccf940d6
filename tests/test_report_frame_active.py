"""Demo section "four-magnet frame: active damping on the e_z / mu envelope"
(mtbctl/report/frame_active.py) and the summary it reads (experiments/control/
frame_table.py ``summary``)."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import pytest

from experiments.control import frame_table as ft
from mtbctl.report.frame_active import SUMMARY_FILE, _envelope, _nominal, worst_cases
from mtbctl.report.registry import ReportContext

ROOT = Path(__file__).resolve().parents[1]


def _run(label: str, scenario: str, vib: float, ratio: float = 1.0, lost: float = 0.0):
    return {"label": label, "scenario": scenario, "status": "ok", "F_B_demand": 1000.0,
            "metrics": {"F_B_vib_rms": vib, "F_B_vib_pp": 10 * vib, "F_B_eq": 1000.0 * ratio,
                        "stop_contact_lost_s": lost, "dp_rms_bar": 0.5, "saturated_s": 0.0},
            "baseline": {"F_B_vib_rms": 1e4}}


def _doc(rl_worst: float, rl_ratio: float = 1.0):
    sc = ("frame-brake-ez045", "frame-brake-ez080")
    runs = [_run("none", s, 1e4, 0.9, 2.0) for s in sc]
    runs += [_run("lqr-pressure-hp", sc[0], 70.0), _run("lqr-pressure-hp", sc[1], 80.0)]
    runs += [_run("hinf-pressure-hp", sc[0], 75.0)]  # one scenario only: not compared
    runs += [_run("rl-x", sc[0], 60.0), _run("rl-x", sc[1], rl_worst, rl_ratio)]
    return ft.summary(runs)


def test_row_classes():
    assert ft.row_class("rl-bc-sched-frame-p4") == "rl"
    assert ft.row_class("none") == ft.row_class("design-d3") == "passive"
    assert ft.row_class("scheduled-pressure-hp") == "scheduled"
    assert ft.row_class("lqr-pressure-hp") == "fixed-gain linear"
    assert ft.row_class("d3+lqr-voltage-hp per loop") == "fixed-gain linear"


def test_worst_cases_and_envelope_verdict():
    rows = {d["label"]: d for d in worst_cases(_doc(75.0))}
    assert rows["lqr-pressure-hp"]["worst_vib_rms"] == 80.0
    assert rows["lqr-pressure-hp"]["complete"] and not rows["hinf-pressure-hp"]["complete"]
    assert not rows["none"]["in_contract"] and rows["rl-x"]["in_contract"]
    c = _envelope(list(rows.values()))
    assert c is not None and c.verdict == "target met" and "80.0 N" in c.model
    # a higher worst case, or the contract lost, is not met
    assert _envelope(worst_cases(_doc(85.0))).verdict.startswith("target not met")
    assert "contract" in _envelope(worst_cases(_doc(75.0, 1.05))).verdict
    nom = _nominal(_doc(75.0), worst_cases(_doc(75.0)))
    assert nom is not None and nom.verdict == "target met"  # 60 N against 70 N


def test_shipped_summary_matches_the_stored_runs():
    """The summary the demo shows is the one the stored harness runs give (re-render it
    with ``python -m experiments.control.frame_table --table --summary ...``)."""
    shipped = json.loads(resources.files("mtbctl.report").joinpath(SUMMARY_FILE)
                         .read_text("utf-8"))
    now = ft.summary(ft.load_runs(ROOT / ft.DEFAULT_OUT))
    key = lambda r: (r["scenario"], r["label"])  # noqa: E731
    hint = ("the stored frame runs changed: re-render the demo's summary with `python -m "
            "experiments.control.frame_table --table --summary "
            "mtbctl/report/frame_active_table.json`")
    assert sorted(shipped["rows"], key=key) == pytest.approx(
        sorted(now["rows"], key=key)), hint
    assert shipped["scenarios"] == now["scenarios"], hint


def test_section_renders_table_chart_and_targets(tmp_path):
    from mtbctl.report.frame_active import frame_active

    res = frame_active(ReportContext(out=tmp_path))
    assert "lqr-pressure-hp" in res.markdown and "worst" in res.markdown
    assert res.figures[0].is_file() and res.files[0].is_file()
    quantities = [c.quantity for c in res.comparisons]
    assert any("envelope" in q for q in quantities)
    assert all(c.kind == "control" for c in res.comparisons)
