"""Time-domain study analyses: braking (scenarios validated, metrics equal a direct run)
and limit_cycle (thesis 4.3.1 / docs/model_notes.md numbers)."""

from __future__ import annotations

import pytest

from mtbctl.study.errors import StudyError
from mtbctl.study.executors import SerialExecutor
from mtbctl.study.report import build_report
from mtbctl.study.runner import run_study
from mtbctl.study.spec import parse_study
from mtbctl.study.store import StudyStore
from mtbctl.study.timedomain import braking_scenario
from plant.params import BrakeParams
from plant.scenarios import run_braking

TEXT = """\
[study]
name = "brk"
preset = "thesis-ch5"
models = ["single", "double-series"]
scenarios = ["short_43"]
analyses = ["braking"]

[grid]
mu_level = ["high", "low"]
"""


def test_braking_needs_known_scenarios():
    with pytest.raises(StudyError) as err:
        parse_study(TEXT.replace('scenarios = ["short_43"]\n', ""))
    assert err.value.key == "study.analyses" and err.value.line == 5
    assert "needs at least one scenario" in str(err.value) and "short_43" in str(err.value)
    with pytest.raises(StudyError) as err:
        parse_study(TEXT.replace("short_43", "stop_99"))
    assert err.value.key == "study.scenarios" and err.value.line == 5
    assert "stop_60" in str(err.value)


def test_braking_study_matches_direct_simulation(tmp_path):
    study = parse_study(TEXT)
    run_study(study, tmp_path, SerialExecutor(), progress=False)
    with StudyStore.open_existing(tmp_path) as store:
        pts = store.points()
    assert [p["status"] for p in pts] == ["ok"] * 4
    p = pts[3]                                  # double-series, low friction level
    assert (p["model"], p["axes"]["mu_level"], p["scenario"]) == ("double-series", "low",
                                                                   "short_43")
    direct = run_braking("double-series", BrakeParams(**p["params"]),
                         braking_scenario("short_43", "low", 2e-3))
    for name, value in direct.metrics.items():
        assert p["scalars"][f"braking.{name}"] == pytest.approx(value, rel=1e-9, abs=1e-12,
                                                                nan_ok=True)
    # F_B,eq (1.19) is a brake force between zero and the peak of the run
    assert 0 < p["scalars"]["braking.F_B_eq"] < max(p["arrays"]["braking.history.F_B"])
    assert len(p["arrays"]["braking.history.t"]) == 400
    md = build_report(tmp_path).markdown.read_text()
    assert "Braking time histories" in md and "Pareto" in md
    assert "braking.F_B_eq" in md and "braking.F_B_vib_rms" in md


def test_limit_cycle_analysis_on_table_4_1(tmp_path):
    text = """
[study]
name = "lc"
models = ["single"]
analyses = ["limit_cycle"]
[grid]
C_rot = [1.0, 2.0]
"""
    run_study(parse_study(text), tmp_path, SerialExecutor(), progress=False)
    with StudyStore.open_existing(tmp_path) as store:
        unstable, stable = store.points()
    s = unstable["scalars"]
    # Thesis 4.3.1 / docs/model_notes.md: a stable limit cycle near 25 Hz at C_rot = 1 ...
    assert s["limit_cycle.stable"] == 1.0
    assert s["limit_cycle.frequency_hz"] == pytest.approx(25.0, abs=1.5)
    # ... on which the mean brake force is roughly a quarter below the steady value
    # (docs/model_notes.md)
    assert 0.65 < s["limit_cycle.F_B_mean_over_steady"] < 0.85
    # C_rot = 2 is linearly stable (C_rot > 1.57): no cycle, stored as failed with why
    assert stable["status"] == "failed" and "limit_cycle" in stable["error"]


def test_limit_cycle_signals_validated():
    text = """
[study]
name = "lc"
models = ["single"]
analyses = ["limit_cycle"]
[options.limit_cycle]
signals = ["F_Q"]
[grid]
C_rot = [1.0]
"""
    with pytest.raises(StudyError) as err:
        parse_study(text)
    assert err.value.key == "options.limit_cycle" and err.value.line == 6
    assert "'F_Q'" in str(err.value) and "F_B" in str(err.value)


CTRL_TEXT = """\
[study]
name = "ctrl"
models = ["single"]
controllers = ["passive", "lqr-voltage"]
scenarios = ["short_43"]
analyses = ["braking"]

[grid]
mu_level = ["mean"]
"""


def test_unknown_controller_names_key_and_line():
    with pytest.raises(StudyError) as err:
        parse_study(CTRL_TEXT.replace('"lqr-voltage"', '"pid"'))
    assert err.value.key == "study.controllers" and err.value.line == 4
    # the message lists the harness controllers now valid in study files
    assert "'pid' is unknown" in str(err.value) and "lqg-voltage" in str(err.value)
    assert "scheduled-both" in str(err.value)


def test_open_loop_analyses_with_controllers_are_refused():
    """eig describes the passive brake: pairing it with lqr-voltage would store open-loop
    results under the controller's name."""
    text = CTRL_TEXT.replace('analyses = ["braking"]', 'analyses = ["braking", "eig"]')
    with pytest.raises(StudyError) as err:
        parse_study(text)
    assert err.value.key == "study.analyses" and err.value.line == 6
    assert "['eig']" in str(err.value) and "lqr-voltage" in str(err.value)
    # passive only: the same analyses are fine
    parse_study(text.replace('["passive", "lqr-voltage"]', '["passive"]'))


def test_braking_study_runs_harness_controllers(tmp_path):
    """passive and lqr-voltage on the single model, short_43 at the preset's mean mu: both
    points store the braking metrics, and the LQR (designed at 20 km/h, mean mu, as the
    harness' brake-* scenarios) damps the F_B vibration the passive brake shows below
    ~20 km/h: RMS 159 N passive vs 65 N with LQR (measured; activation transient included,
    which bounds the reduction), so assert at least a factor 1.5."""
    study = parse_study(CTRL_TEXT)
    run_study(study, tmp_path, SerialExecutor(), progress=False)
    with StudyStore.open_existing(tmp_path) as store:
        pts = {p["controller"]: p for p in store.points()}
    assert set(pts) == {"passive", "lqr-voltage"}
    assert all(p["status"] == "ok" for p in pts.values())
    pas, lqr = pts["passive"]["scalars"], pts["lqr-voltage"]["scalars"]
    for key in ("F_B_vib_rms", "F_B_vib_pp", "F_B_eq", "source_energy_J",
                "u_rms", "stopping_distance_m"):
        assert f"braking.{key}" in lqr and f"braking.{key}" in pas
    assert lqr["braking.F_B_vib_rms"] < pas["braking.F_B_vib_rms"] / 1.5
    # the mean force stays within 5 %, and with it the stopping distance it gives
    assert lqr["braking.F_B_eq"] == pytest.approx(pas["braking.F_B_eq"], rel=0.05)
    assert lqr["braking.stopping_distance_m"] == pytest.approx(
        pas["braking.stopping_distance_m"], rel=0.06)
    # the supply acts around its 100 V nominal (Table 4.1)
    assert 90.0 < lqr["braking.u_rms"] < 110.0
