"""The four-magnet evaluation table's bookkeeping (experiments/control/frame_table.py):
the envelope scenarios, designs made once per process and the worst-case summaries."""

from __future__ import annotations

import json

import pytest

from controllers import catalogue
from controllers.scenarios import FRAME_ENVELOPE, SCENARIOS
from controllers.washout import Washout
from experiments.control import frame_table as ft
from plant.presets import preset


def test_envelope_scenarios_are_frame_braking_runs_off_the_table():
    want = {"frame-brake-ez020-low": (0.2e-3, "low"), "frame-brake-ez060-high": (0.6e-3, "high"),
            "frame-brake-ez100-high": (1.0e-3, "high"), "frame-brake-ez100-low": (1.0e-3, "low")}
    assert set(FRAME_ENVELOPE) == set(want)
    table = SCENARIOS["frame-brake-ez045"]
    for name, (ez, lvl) in want.items():
        sc = SCENARIOS[name]
        assert (sc.e_z, sc.mu_level, sc.family) == (pytest.approx(ez), lvl, "frame")
        # the same braking run as the table's cells, only e_z and mu differ
        assert (sc.v0, sc.decel, sc.v_end, sc.kick, sc.start, sc.design_v) == \
            (table.v0, table.decel, table.v_end, table.kick, table.start, table.design_v)
    assert not set(FRAME_ENVELOPE) & set(ft.SCENARIOS)


@pytest.fixture
def restore_catalogue():
    before = dict(catalogue.CONTROLLERS)
    yield
    catalogue.CONTROLLERS.clear()
    catalogue.CONTROLLERS.update(before)


def test_design_once_designs_once_and_copies(restore_catalogue):
    calls = []

    def fake(lp, model, p, Ts):
        calls.append(Ts)
        return catalogue.CONTROLLERS["lqr-pressure"](lp, model, p, Ts)

    catalogue.CONTROLLERS["robust-pressure"] = fake
    ft.design_once(("robust-pressure",))
    ft.design_once(("robust-pressure",))  # idempotent: not wrapped twice
    p = preset("thesis-ch5")
    a, _, _ = catalogue.design_controller("robust-pressure", "single", p, "brake-mean")
    b, _, _ = catalogue.design_controller("robust-pressure", "single", p, "brake-mean")
    hp, _, _ = catalogue.design_controller("robust-pressure-hp", "single", p, "brake-mean")
    assert calls == [1e-3]
    assert a is not b and (a.K == b.K).all()
    assert isinstance(hp, Washout) and (hp.controller.K == a.K).all()
    catalogue.design_controller("robust-pressure", "single", p, "brake-mean", sample_time=2e-3)
    assert calls == [1e-3, 2e-3]  # another design point is designed


def _run(scenario, label, vib, ratio=1.0, lost=0.0):
    return {"scenario": scenario, "label": label, "status": "ok", "F_B_demand": 1000.0,
            "metrics": {"F_B_vib_rms": vib, "F_B_vib_pp": 4 * vib, "F_B_eq": 1000.0 * ratio,
                        "stop_contact_lost_s": lost, "u_min": 120.0, "u_max": 120.0,
                        "dp_rms_bar": 0.5, "saturated_s": 0.0, "closed_loop_max_re": None}}


def test_worst_cases_of_the_table_cells_and_of_the_envelope(tmp_path):
    runs = [_run("frame-brake-ez045", "a", 70.0), _run("frame-brake-ez080-high", "a", 50.0),
            _run("frame-brake-ez100-high", "a", 300.0, ratio=1.03, lost=0.2),
            _run("frame-brake-ez045", "b", 90.0)]
    (tmp_path / "runs").mkdir()
    for k, r in enumerate(runs):
        (tmp_path / "runs" / f"{k}.json").write_text(json.dumps(r))
    md = ft.write_table(tmp_path)
    doc = json.loads((tmp_path / "table.json").read_text())
    assert doc["envelope"]["a"]["worst_vib_rms"] == 70.0  # the four cells only
    assert doc["envelope_all"]["a"]["worst_vib_rms"] == 300.0
    assert doc["envelope_all"]["a"]["worst_lost_s"] == 0.2
    assert doc["envelope_all"]["a"]["worst_force_dev"] == pytest.approx(0.03)
    assert "ez100-high | a | 300 " in md and "1.030*" in md
    # rows in scenario order: the table's cells, then the envelope runs
    order = [ln.split("|")[1].strip() for ln in md.splitlines()
             if ln.startswith("| ez")]
    assert order == ["ez045", "ez045", "ez080-high", "ez100-high"]
