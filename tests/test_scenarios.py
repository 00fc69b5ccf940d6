"""Tests of plant.scenarios: braking manoeuvres, critical speeds, evaluation metrics."""

from __future__ import annotations

import numpy as np
import pytest

from plant.errors import ModelError, ParameterError
from plant.metrics import DEFAULT_VEHICLE_MASS, METRIC_KEYS, equivalent_brake_force
from plant.params import BrakeParams
from plant.scenarios import (
    Scenario,
    critical_speed,
    run_braking,
    speed_windows,
    vibration_onset_speed,
)
from plant.simulate import SimResult
from plant.units import kmh_to_ms
from tests.cli_run import run_cli


@pytest.fixture(scope="module")
def single_run():
    p = BrakeParams()
    return run_braking("single", p, Scenario(v0=kmh_to_ms(60.0), decel=1.0)), p


def test_scenario_times():
    sc = Scenario(v0=kmh_to_ms(60.0), decel=1.0, v_off=kmh_to_ms(10.0))
    assert sc.stop_time() == pytest.approx(kmh_to_ms(60.0), rel=1e-3)
    assert sc.off_time() == pytest.approx(kmh_to_ms(50.0), rel=1e-4)
    assert sc.end_time() == pytest.approx(sc.off_time() + 0.5)


def test_single_stable_at_high_speed_vibrates_below_critical(single_run):
    """Mean mu (Table 2.2): stable at high speed, self-excited below the critical speed,
    which lies where Re(lambda) of the linearisation along v crosses zero (Fig. 4.4(e))."""
    br, p = single_run
    v_c = critical_speed("single", p, "mean")["critical_kmh"]
    assert 20.0 < v_c < 30.0
    w = br.windows
    hi = (w["v_kmh"] > v_c + 10) & (w["v_kmh"] < 50)
    lo = (w["v_kmh"] < v_c - 10)
    # Above: the activation transient decays as the speed falls; below: growth.
    assert np.all(np.diff(w["rms"][hi]) > 0)  # windows ascending in v: decays in time
    assert w["rms"][lo].max() > 100 * w["rms"][hi].min()
    # Peak of the PSD near the 25 Hz of the limit cycle (docs/model_notes.md)
    assert w["peak_frequency_hz"][lo].mean() == pytest.approx(25.0, abs=2.0)


def test_simulated_onset_matches_critical_speed(single_run):
    br, p = single_run
    v_c = critical_speed("single", p, "mean")["critical_kmh"]
    assert vibration_onset_speed(br.sim, br.t_on, br.t_off) == pytest.approx(v_c, abs=2.0)


def test_series_asymmetric_mode_loses_stability_at_higher_speed():
    """Thesis 4.4: series wiring amplifies the asymmetric mode (factor 1 + 2e), so it
    loses stability at a higher speed than the parallel double model; checked in the
    simulation via the asymmetric deflection alpha_A - alpha_B."""
    p = BrakeParams()
    v_s = critical_speed("double-series", p)["critical_kmh"]
    v_p = critical_speed("double-parallel", p)["critical_kmh"]
    v_1 = critical_speed("single", p)["critical_kmh"]
    assert v_s > v_p + 10.0
    assert v_p == pytest.approx(v_1, abs=1e-6)  # parallel = two single models (docs/model_notes.md)
    sc = Scenario(v0=kmh_to_ms(60.0), decel=0.5)
    br = run_braking("double-series", p, sc)
    asym = br.sim["alpha_A"] - br.sim["alpha_B"]
    assert vibration_onset_speed(br.sim, br.t_on, br.t_off, signal=asym) == \
        pytest.approx(v_s, abs=2.0)


def test_equivalent_brake_force_definition():
    """(1.17)-(1.19) on a synthetic run: F_B,eq = int F v dt / int v dt."""
    t = np.linspace(0.0, 10.0, 1001)
    v = 10.0 - t
    F = 1000.0 + 10.0 * t
    res = SimResult("x", t, np.zeros((t.size, 1)), np.zeros((t.size, 1)), F[:, None],
                    ("a",), ("u",), ("F_B",), {}, {"v": v})
    exact = (1000 * 50 + 10 * (10 * 50 - 1000 / 3)) / 50.0
    assert equivalent_brake_force(res, 0.0, 10.0) == pytest.approx(exact, rel=1e-4)


def test_metrics_and_windows(single_run):
    br, _ = single_run
    m = br.metrics
    for key in ("F_B_vib_rms", "F_B_vib_pp", "stop_contact_lost_s", "F_B_eq",
                "stopping_distance_m", "source_energy_J", "u_rms", "du_rms",
                "alpha_max_abs", "alpha_amp"):
        assert np.isfinite(m[key])
    assert set(m) == set(METRIC_KEYS)  # the one metric set (plant.metrics)
    # v0^2 / (2 a) for 60 km/h at 1 m/s^2, from activation at 0.3 s
    v0 = kmh_to_ms(60.0)
    assert br.profile_distance_m == pytest.approx(v0**2 / 2 - (v0 * 0.3 - 0.045), rel=1e-3)
    assert m["F_B_eq"] > 0
    # the metric: distance the run's F_B,eq gives for the vehicle mass per magnet
    v_on = float(br.sim.params["v"][np.searchsorted(br.sim.t, br.t_on - 1e-12)])
    assert m["stopping_distance_m"] == pytest.approx(
        v_on**2 / (2 * m["F_B_eq"] / DEFAULT_VEHICLE_MASS), rel=1e-6)
    # passive run at the scheduled voltage: no deviation from the nominal command
    assert m["du_rms"] == pytest.approx(0.0, abs=1e-9)
    assert np.isnan(m["F_B_eq_ratio"])  # no demand given
    w = speed_windows(br.sim, t_start=br.t_on, t_end=br.t_off)
    assert np.all(np.diff(w["v_kmh"]) == pytest.approx(1.0))
    assert w["psd"].shape == (w["v_kmh"].size, w["freq_hz"].size)
    # brake off below 10 km/h: no voltage after t_off
    assert np.all(br.sim["u_src"][br.sim.t > br.t_off + 1e-9] == 0.0)


def test_bad_scenarios():
    with pytest.raises(ParameterError, match="not after activation"):
        run_braking("single", BrakeParams(), Scenario(t_on=5.0, t_off=1.0))


def test_one_scenario_type_for_manoeuvres_and_the_harness():
    """The harness catalogue holds plant.scenarios.Scenario objects (SI); one
    scenario_params serves both; run_braking refuses a scenario it cannot start."""
    from controllers.scenarios import SCENARIOS, design_params
    from plant.presets import preset
    from plant.scenarios import Scenario, scenario_params

    assert all(type(sc) is Scenario for sc in SCENARIOS.values())
    p = preset("thesis-ch5-frame")
    sc = SCENARIOS["frame-brake-ez080"]
    q = scenario_params(p, sc)
    assert (q.e_z, q.friction_law, q.mu_level) == (0.8e-3, "fit", "mean")
    assert q.v == pytest.approx(kmh_to_ms(43.2))
    d = design_params(p, sc)  # designs at 20 km/h, mean mu, the preset's e_z
    assert (d.v, d.e_z) == (pytest.approx(kmh_to_ms(20.0)), p.e_z)
    assert sc.end_time() == pytest.approx((kmh_to_ms(43.2) - kmh_to_ms(3.0)) / 1.6)
    nominal = SCENARIOS["nominal"]  # the preset's own speed and friction law
    q = scenario_params(BrakeParams(), nominal)
    assert q == BrakeParams()
    with pytest.raises(ParameterError, match="start='rest'"):
        run_braking("single", BrakeParams(), SCENARIOS["brake-mean"])
    with pytest.raises(ParameterError, match="needs t_end"):
        Scenario(kind="constant")
    with pytest.raises(ParameterError, match="start = 'upside-down'"):
        Scenario(start="upside-down")


def test_scenario_modifiers_change_the_named_fields_only():
    from controllers.scenarios import SCENARIOS, scenario_by_name

    base = SCENARIOS["frame-brake-ez045"]
    sc = scenario_by_name("frame-brake-ez045:e_z_mm=0.3, mu=high,decel=2,v0_kmh=30")
    assert sc.e_z == pytest.approx(0.3e-3) and sc.mu_level == "high"
    assert sc.decel == 2.0 and sc.v0 == pytest.approx(30 / 3.6)
    assert (sc.kick, sc.v_end, sc.design_v, sc.start) == (base.kick, base.v_end,
                                                         base.design_v, base.start)
    assert sc.name.startswith("frame-brake-ez045:") and "modified" in sc.description
    assert scenario_by_name("frame-brake-ez045") is base


@pytest.mark.parametrize("spec, words", [
    ("frame-brake-ez045:e_z_mm=20", ("e_z_mm", "20", "[0, 10]")),
    ("frame-brake-ez045:decel=nan", ("decel", "nan", "0.05")),
    ("frame-brake-ez045:decel=fast", ("decel", "not a number")),
    ("frame-brake-ez045:mu=hgh", ("mu", "hgh", "high, mean, low")),
    ("frame-brake-ez045:speed=3", ("speed", "e_z_mm")),
    ("frame-brake-ez045:v_end_kmh=50", ("v_end_kmh", "43.2")),
    ("frame-brake-ez045:decel", ("key=value",)),
    ("frame-brake-ez045:", ("empty",)),
    ("brake-mean:e_z_mm=0.3", ("frame",)),
    ("brake-mean:t_end_s=3", ("constant-speed",)),
    ("nominal:mu=high", ("no levels",)),
    ("nomnal:mu=high", ("nomnal", "nominal")),
])
def test_scenario_modifier_errors_name_key_value_range(spec, words):
    from controllers.scenarios import scenario_by_name

    with pytest.raises(ModelError) as e:
        scenario_by_name(spec)
    for w in words:
        assert w in str(e.value)


def test_modified_braking_run_and_e_z_override_refused(capsys):
    from controllers.evaluation import evaluate

    r = evaluate("none", "brake-mean:mu=high,v0_kmh=30,decel=2.5", "single",
                 speed_range=False)
    v = r.sim.params["v"]
    assert v[0] == pytest.approx(30 / 3.6) and r.sim.t[-1] < 30 / 3.6 / 2.5
    code = run_cli(["evaluate", "-m", "four-magnet", "--scenario", "frame-brake-ez045",
                    "--set", "e_z=0.3e-3", "-c", "none"])
    assert code == 2 and "frame-brake-ez045:e_z_mm=0.3" in capsys.readouterr().err


def test_split_scenario_list_keeps_modifiers_with_their_name():
    from controllers.scenarios import split_scenario_list

    assert split_scenario_list("a, b:mu=high,decel=2,c,d:e_z_mm=0.3") == [
        "a", "b:mu=high,decel=2", "c", "d:e_z_mm=0.3"]
    assert split_scenario_list("table,envelope") == ["table", "envelope"]


def test_evaluate_integrator_choice():
    from controllers.evaluation import evaluate

    with pytest.raises(ModelError, match="integrator 'rk9' is unknown"):
        evaluate("none", "const20", "single", speed_range=False, integrator="rk9")
    r = evaluate("none", "const20", "single", speed_range=False)
    assert r.info["integrator"] == "cvodes"  # auto off the frame
