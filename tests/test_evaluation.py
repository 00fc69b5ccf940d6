"""Evaluation harness (controllers/evaluation.py), metric set (plant/metrics.py) and
gain scheduling over speed (controllers/scheduling.py)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.catalogue import design_controller
from controllers.closed_loop import closed_loop_max_re
from controllers.evaluation import evaluate
from controllers.robustness import robustness
from controllers.scenarios import SCENARIOS
from controllers.scheduling import params_at_speed
from plant.errors import ModelError
from plant.metrics import METRIC_KEYS, run_metrics
from plant.params import BrakeParams
from plant.simulate import SimResult
from plant.units import kmh_to_ms

P4 = BrakeParams()


def _synthetic(fb: np.ndarray, t: np.ndarray, fb_a=None) -> SimResult:
    outputs = ("F_B",) if fb_a is None else ("F_B", "F_B_A", "F_B_B")
    y = fb[:, None] if fb_a is None else np.column_stack([fb, fb_a, fb - fb_a])
    return SimResult("synthetic", t, np.zeros((t.size, 1)), np.full((t.size, 1), 100.0), y,
                     ("alpha",), ("u_cmd",), outputs, {})


def test_metrics_on_known_signals():
    t = np.arange(0, 2.0, 1e-4)
    fb = 1000.0 + 100.0 * np.sin(2 * np.pi * 25 * t)
    m = run_metrics(_synthetic(fb, t), 0.5, 1.5, v=2.0, u_limits=([0.0], [90.0]))
    assert set(METRIC_KEYS) <= set(m)
    assert m["F_B_vib_rms"] == pytest.approx(100 / np.sqrt(2), rel=1e-3)
    assert m["F_B_vib_pp"] == pytest.approx(200.0, rel=1e-3)
    assert m["F_B_eq"] == pytest.approx(1000.0, rel=1e-4)  # (1.19) at constant speed
    assert m["stop_contact_lost_s"] == 0.0
    assert m["saturated_s"] == pytest.approx(1.0, rel=1e-6)  # 100 V > 90 V all window
    # s = v0^2 / (2 F_eq / m): 4 / (2 * 1000 / 1800) = 3.6 m
    assert m["stopping_distance_m"] == pytest.approx(3.6, rel=1e-4)
    # One magnet pulling half of each period: contact lost 50 % of the time.
    fa = 500.0 * np.sin(2 * np.pi * 25 * t)
    m2 = run_metrics(_synthetic(fb, t, fa), 0.5, 1.5, v=2.0)
    assert m2["stop_contact_lost_s"] == pytest.approx(0.5, abs=0.01)


def test_unknown_names():
    with pytest.raises(ModelError, match="scenario 'moon' is unknown"):
        evaluate("lqr-voltage", "moon")
    with pytest.raises(ModelError, match="controller 'pid' is unknown"):
        evaluate("pid", "nominal")


def test_nominal_run_has_metrics_and_baseline():
    r = evaluate("lqr-voltage", "nominal", "single")
    s = r.summary()
    for k in ("F_B_vib_rms", "F_B_vib_pp", "F_B_eq", "stop_contact_lost_s",
              "stopping_distance_m", "u_rms", "saturated_s", "closed_loop_max_re"):
        assert k in s["metrics"] and k in s["baseline"]
    # Baseline on the limit cycle: F_B,eq a quarter below steady (docs/model_notes.md), contact
    # lost periodically; controlled: vibration gone, brake force back within 5 %.
    F_st = r.info["F_B_steady"]
    assert r.baseline["F_B_eq"] / F_st == pytest.approx(0.76, abs=0.06)
    assert r.baseline["stop_contact_lost_s"] > 0.3
    assert r.metrics["F_B_eq"] == pytest.approx(F_st, rel=0.05)
    assert r.metrics["F_B_vib_rms"] < 0.01 * r.baseline["F_B_vib_rms"]
    assert r.metrics["stop_contact_lost_s"] == 0.0
    assert r.metrics["saturated_s"] == 0.0
    assert r.metrics["closed_loop_max_re"] < 0 < r.baseline["closed_loop_max_re"]


@pytest.mark.parametrize("model", ["single", "double-series"])
def test_scheduled_stable_over_speed_fixed_pressure_fails(model):
    """Scheduled LQR (voltage + individual cylinders) keeps the linearised loop stable
    over 5-70 km/h along mean mu(v); a fixed pressure LQR designed at 20 km/h loses
    stability at low speed (5 and 10 km/h), where the friction slope is steepest."""
    sched, _, m = design_controller("scheduled-both", model, P4, "brake-mean")
    r = closed_loop_max_re(sched, m, P4)
    assert max(r["open_loop_max_re"]) > 1.0  # unstable open loop (Re up to 1.8 / 4.0)
    assert r["max_re_overall"] < -0.1
    fixed, _, m2 = design_controller("lqr-pressure", model, P4, "brake-mean")
    r2 = closed_loop_max_re(fixed, m2, P4)
    assert r2["unstable_v_kmh"] == [5.0, 10.0]
    assert r2["max_re"][r2["v_kmh"].index(20.0)] < 0  # stable at its design point
    if model == "single":
        # The fixed voltage LQR does not fail anywhere in 5-70 km/h (mean mu).
        fv, _, m3 = design_controller("lqr-voltage", model, P4, "brake-mean")
        assert closed_loop_max_re(fv, m3, P4)["max_re_overall"] < -2.0


def test_robustness_off_design_mu():
    fixed, _, m = design_controller("lqr-pressure", "single", P4, "brake-mean")
    rob = robustness(fixed, m, P4, levels=("high", "low"), v_kmh=(5, 20, 40))
    assert set(rob) == {"high", "low"}
    # High mu: larger friction moment and slope, the fixed pressure loop fails at 5 km/h.
    assert 5.0 in rob["high"]["unstable_v_kmh"]
    assert rob["low"]["max_re"][1] < 0


def test_params_at_speed_follows_fit():
    p = params_at_speed(P4, 20 / 3.6, "high")
    assert p.mu_G == pytest.approx(1.2 / (0.08 * 30 + 2))  # (2.3), Table 2.2
    assert p.k_mu < 0


@pytest.mark.slow
def test_braking_double_series_scheduled_keeps_stop_contact():
    """Braking 70 -> 3 km/h, mean mu(v) (the whole 5-70 km/h range): uncontrolled, the
    asymmetric mode grows below ~43 km/h and the stops lose contact periodically; the
    scheduled controller (voltage + individual cylinders) keeps contact throughout."""
    r = evaluate("scheduled-both", "brake70-mean", "double-series", speed_range=False)
    assert r.baseline["stop_contact_lost_s"] > 1.0
    assert r.metrics["stop_contact_lost_s"] == 0.0
    assert r.metrics["F_B_vib_rms"] < 0.05 * r.baseline["F_B_vib_rms"]
    assert r.metrics["alpha_amp"] < 0.1 * r.baseline["alpha_amp"]
    assert r.metrics["F_B_eq"] == pytest.approx(r.info["F_B_steady"], rel=0.02)
    assert r.metrics["saturated_s"] == 0.0
    assert SCENARIOS["brake70-mean"].v0 == pytest.approx(kmh_to_ms(70.0))


@pytest.mark.slow
def test_report_section_active_vs_passive(tmp_path):
    from mtbctl.report.control import active_vs_passive
    from mtbctl.report.registry import ReportContext

    res = active_vs_passive(ReportContext(out=tmp_path, resolution=0.15))
    assert (tmp_path / "control_bars_nominal.png").stat().st_size > 1000
    assert "lqr-voltage" in res.markdown and "lqr-pressure" in res.markdown
    verdicts = {c.quantity: c.verdict for c in res.comparisons}
    # active control is beyond the thesis: its rows read "target met" / "not met"
    assert verdicts["voltage LQR: F_B,eq / steady F_B"] == "target met"
    assert not list(tmp_path.glob(".*"))


def test_virtual_damper_cannot_reach_series_asymmetric_mode():
    """Series loop: the asymmetric mode keeps the loop current constant (docs/model_notes.md,
    docs/model_notes.md), so current feedback leaves its eigenvalue unchanged; on the single
    model the same feedback damps the vibration at 20 km/h."""
    c, _, m = design_controller("virtual-damper", "double-series", P4, "brake-mean")
    r = closed_loop_max_re(c, m, P4, v_kmh=(5, 20))
    np.testing.assert_allclose(r["max_re"], r["open_loop_max_re"], rtol=1e-3)
    c1, _, m1 = design_controller("virtual-damper", "single", P4, "brake-mean")
    r1 = closed_loop_max_re(c1, m1, P4, v_kmh=(20,))
    assert r1["open_loop_max_re"][0] > 0 > r1["max_re"][0]



def test_plants_along_speed_follow_mu_of_v():
    """One linearisation loop along mu(v) serves the closed-loop scan and the robust grid."""
    from controllers.scheduling import V_EPS_FIT, plants_along_speed
    from plant.actuation import actuated_model
    from plant.friction import mu_fit, mu_fit_slope
    from plant.models import get_model
    from plant.params import BrakeParams
    from plant.units import kmh_to_ms

    def model(p):
        return actuated_model(get_model("single", p), "voltage")

    p = BrakeParams()  # linear law: mu_G, k_mu taken from the fit at each speed
    got = list(plants_along_speed(model(p), p, [10.0, 30.0], "high"))
    assert [v for v, _ in got] == [10.0, 30.0]
    for v, lp in got:
        assert lp.params.v == pytest.approx(kmh_to_ms(v), rel=1e-15)
        assert lp.params.mu_G == pytest.approx(float(mu_fit(kmh_to_ms(v), "high")))
        assert lp.params.k_mu == pytest.approx(float(mu_fit_slope(kmh_to_ms(v), "high")))
        assert lp.params.v_eps == 0.0
    pf = p.replace(friction_law="fit", v_eps=0.0)
    (_, lpf), = plants_along_speed(model(pf), pf, [20.0])
    assert lpf.params.v_eps == V_EPS_FIT and lpf.params.mu_level == "mean"
