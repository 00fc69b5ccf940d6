"""Active damping on the four-magnet flexible frame (plant/frame/model.py).

Operating point: preset thesis-ch5-frame (Tables 5.1/5.3), 20 km/h, mean mu (fit 2.3),
e_z = 0.47 mm, original wiring (A+D, B+C) unless stated. Reference numbers are this
model's own (plant/frame/NOTES.md: asym2 +2.59 1/s at 27.7 Hz, sym1 17.0 Hz, asym1
11.3 Hz at 20 km/h); the thesis has no active-control numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers.evaluation import evaluate
from controllers.linear_plant import build_plant, linear_plant
from controllers.lqr import design_lqr
from controllers.modal import modal_controllability
from controllers.observer import default_measurements
from plant.actuation import nominal_input
from plant.errors import ModelError
from plant.frame.steady import frame_steady_state
from plant.models import get_model
from plant.presets import preset

P20 = preset("thesis-ch5-frame").replace(v=20 / 3.6)
PRESSURES = ("p_cmd_A", "p_cmd_B", "p_cmd_C", "p_cmd_D")


@pytest.fixture(scope="module")
def base_op():
    m = get_model("four-magnet", P20)
    return m, frame_steady_state(m, P20)


@pytest.fixture(scope="module")
def lp_ind():
    return linear_plant("four-magnet", P20, actuation="both-individual")


@pytest.fixture(scope="module")
def lp_common():
    return linear_plant("four-magnet", P20, actuation="both")


def test_per_corner_inputs_add_to_F_cyl(base_op):
    _, op = base_op
    m = build_plant("four-magnet", P20, "both-individual").info
    assert m.base_inputs == ("u_src", "F_cyl_A", "F_cyl_B", "F_cyl_C", "F_cyl_D")
    from plant.frame.model import frame_model

    mi = frame_model("original", P20, cylinder_inputs=True)
    # F_cyl = 0 plus 3000 N per corner input is the same plant as F_cyl = 3000 N
    op_i = frame_steady_state(mi, P20.replace(F_cyl=0.0), u=[120.0, *[3000.0] * 4])
    np.testing.assert_allclose(op_i.x, op.x, rtol=0, atol=1e-9 * np.abs(op.x).max())
    # a scalar u sets u_src and leaves the corner inputs at 0 N
    op_s = frame_steady_state(mi, P20, u=120.0)
    np.testing.assert_allclose(op_s.x, op.x, rtol=0, atol=1e-9 * np.abs(op.x).max())


@pytest.mark.parametrize("actuation", ["both", "both-individual", "pressure-individual"])
def test_actuated_steady_state_is_the_base_one(base_op, actuation):
    base, op = base_op
    m = build_plant("four-magnet", P20, actuation)
    u0 = nominal_input(m, P20)
    lp = linear_plant(m, P20)
    nb = base.n_states
    # exactly the base steady state (same solver on the same inputs), actuators at rest
    np.testing.assert_array_equal(lp.op.x[:nb], op.x)
    assert np.allclose(lp.op.x[nb:][-4 if "individual" in actuation else -1:],
                       u0[-4 if "individual" in actuation else -1:])
    # and a steady state of the ACTUATED model (residual at the solver's floor, 1e-6)
    assert lp.op.residual < 1e-6
    assert abs(lp.op.outputs["F_B"] - op.outputs["F_B"]) < 1e-9 * op.outputs["F_B"]


def test_linearisation_names_and_sizes(lp_ind):
    assert lp_ind.sys.A.shape == (77, 77)  # 72 frame + u_conv + 4 p_cyl
    assert lp_ind.input_names == ("u_cmd", *PRESSURES)
    assert lp_ind.state_names[-5:] == ("u_conv", "p_cyl_A", "p_cyl_B", "p_cyl_C", "p_cyl_D")
    meas = default_measurements(lp_ind)
    assert meas[:4] == ("i_AD", "i_BC", "F_B_A", "F_B_C")
    assert {"bend_rod_front", "bend_beam_L", "acc_y_A", "acc_y_D"} <= set(meas)
    # no feedthrough from any input to the sensors (accelerations go through p_cyl)
    D = np.asarray(lp_ind.sys.D)[[lp_ind.output_names.index(n) for n in meas]]
    assert np.abs(D).max() == 0.0


def test_pbh_common_inputs_cannot_reach_asymmetric_modes(lp_common, lp_ind):
    gu = modal_controllability(lp_common, ["u_cmd"])
    gp = modal_controllability(lp_common, ["p_cmd"])
    gi = modal_controllability(lp_ind, PRESSURES)
    # open-loop modes (plant/frame/NOTES.md: 27.7 / 17.0 / 11.3 Hz, asym2 Re +2.59 1/s)
    assert gi["asym2"].eigenvalue.real == pytest.approx(2.59, abs=0.05)
    assert gi["asym2"].freq_hz == pytest.approx(27.7, abs=0.2)
    # left/right symmetry: common voltage / pressure do not reach asym1, asym2 at all
    for lbl in ("asym2", "asym1"):
        assert gu[lbl].total < 1e-8 * gu["sym1"].total
        assert gp[lbl].total < 1e-8 * gp["sym1"].total
    # measured: sym1 6.4e-5 m/s per V (voltage), 1.5e-4 m/s per bar (common pressure)
    assert gu["sym1"].total == pytest.approx(6.38e-5, rel=0.05)
    assert gp["sym1"].total == pytest.approx(1.49e-4, rel=0.05)
    # individual cylinders reach asym2: 9.4e-5 (A, C) / 9.8e-5 (B, D) m/s per bar each
    assert gi["asym2"].gains["p_cmd_A"] == pytest.approx(9.42e-5, rel=0.05)
    assert gi["asym2"].gains["p_cmd_B"] == pytest.approx(9.81e-5, rel=0.05)
    assert gi["asym1"].total > gi["asym2"].total > gi["sym1"].total


def test_pbh_design_d3_voltage():
    lp = linear_plant("four-magnet", P20, actuation="both", design="d3")
    g = modal_controllability(lp, ["u_cmd"])
    # D3 stabilises asym2 passively (plant/frame/NOTES.md -0.43 1/s at 20 km/h) but a common
    # voltage still cannot reach it; the symmetric mode is unchanged by D3 (exact)
    assert g["asym2"].eigenvalue.real < 0
    assert g["asym2"].total < 1e-8 * g["sym1"].total
    assert g["sym1"].total == pytest.approx(6.38e-5, rel=0.05)


def test_pressure_lqr_stabilises_at_design_point(lp_ind):
    c = design_lqr(lp_ind, "pressure", sample_time=1e-3, margins=False)
    E = c.design_info["closed_loop_eigenvalues"]
    assert E.real.max() < -1.0  # measured -3.35 1/s (open loop +2.59)
    assert c.design_info["riccati_residual"] < 1e-8
    with pytest.raises(Exception, match="not controllable"):
        design_lqr(lp_ind, "voltage", sample_time=1e-3, margins=False)


@pytest.mark.slow
def test_frame_scenario_short_run():
    r = evaluate("lqr-pressure", "frame-const20-ez047", "four-magnet", speed_range=False)
    assert r.info["integrator"] == "trapezoidal"  # auto on the frame
    m, b = r.metrics, r.baseline
    # from the 0.1 mm asym2 nudge the open loop grows (Re +2.59 1/s); measured vibration
    # RMS 1054 N open loop, 177 N with the pressure LQR, pressure 1.3 bar RMS deviation
    assert m["F_B_vib_rms"] < 0.4 * b["F_B_vib_rms"]
    assert m["stop_contact_lost_s"] == 0.0
    assert abs(m["F_B_eq"] / b["F_B_eq"] - 1) < 0.01
    assert 0.2 < m["dp_rms_bar"] < 5


def test_scenario_family_mismatch():
    with pytest.raises(ModelError, match="frame"):
        evaluate("none", "brake-mean", "four-magnet", speed_range=False)
    with pytest.raises(ModelError, match="frame"):
        evaluate("none", "frame-const20-ez047", "single", speed_range=False)


def test_robustness_ez_at_design_point_equals_design(lp_ind):
    from controllers.catalogue import split_combination
    from controllers.robustness import robustness_ez

    c = design_lqr(lp_ind, "pressure", sample_time=1e-3, margins=False)
    r = robustness_ez(c, lp_ind.model, preset("thesis-ch5-frame"), e_z_mm=(0.47,),
                      levels=("mean",), v_kmh=(20,))
    # the ZOH closed loop re-linearised at the design point = the design's eigenvalues
    E = c.design_info["closed_loop_eigenvalues"]
    assert r["mean"]["max_re"][0] == pytest.approx(E.real.max(), abs=1e-6)
    assert r["mean"]["stable_e_z_mm"] == [0.47]
    assert split_combination("design-d3+lqr-voltage-hp") == ("design-d3", "lqr-voltage-hp")
    with pytest.raises(ModelError):
        split_combination("design-d3+nonsense")


@pytest.mark.slow
def test_cli_evaluate_four_magnet(capsys):
    """``mtbctl evaluate --model four-magnet`` (default preset thesis-ch5-frame)."""
    import json

    from mtbctl.cli import main

    try:
        main(["evaluate", "--model", "four-magnet", "--scenario", "frame-const20-ez047",
              "-c", "lqr-pressure-hp", "--json"])
    except SystemExit as exc:
        assert int(exc.code or 0) == 0
    data = json.loads(capsys.readouterr().out)
    run = data["runs"][0]
    assert run["model"] == "four-magnet" and run["controller"] == "lqr-pressure-hp"
    for k in ("F_B_vib_rms", "F_B_vib_pp", "F_B_eq", "stop_contact_lost_s",
              "stopping_distance_m", "u_rms", "saturated_s", "closed_loop_max_re"):
        assert k in run["metrics"] and k in run["baseline"]
    # stable over 5-70 km/h (measured max Re -0.40 1/s); the open loop is not (+2.7)
    assert run["metrics"]["closed_loop_max_re"] < 0 < run["baseline"]["closed_loop_max_re"]
    assert run["metrics"]["F_B_vib_rms"] < run["baseline"]["F_B_vib_rms"]


def test_frame_bryson_rule_and_mode_nudge(lp_ind):
    from controllers.lqr import FRAME_Y_SCALE, bryson_weights
    from plant.frame.linear_modes import mode_nudge

    w = bryson_weights(lp_ind, PRESSURES, rel=10.0)
    nq = lp_ind.model.info.n_q
    T = lp_ind.model.info.maps
    names = lp_ind.state_names
    s_q = np.array([w.state_scale[n] for n in names[:nq]])
    # a coordinate at its scale moves the most sensitive magnet point by 10 x 1e-5 m
    pts = [n for n in T if n.endswith("_c") or n[-1] in "12"]
    Y = np.abs(np.vstack([T[n][1] for n in pts])).max(axis=0)
    moving = Y > 1e-9 * Y.max()
    np.testing.assert_allclose((s_q * Y)[moving], 10 * FRAME_Y_SCALE, rtol=1e-12)
    assert np.all(s_q[~moving] > 1e5 * s_q[moving].max())
    s_qd = np.array([w.state_scale[n] for n in names[nq:2 * nq]])
    np.testing.assert_allclose(s_qd / s_q, s_qd[0] / s_q[0], rtol=1e-12)
    # inputs: distance of 6.8 bar to the 10 bar limit
    assert w.input_scale["p_cmd_A"] == pytest.approx(3.2e5, rel=1e-9)
    dx = mode_nudge(lp_ind.model, lp_ind.op, "asym2", 1e-4)
    assert abs(T["A1"][1] @ dx[:nq]) == pytest.approx(1e-4, rel=1e-12)
    assert np.all(dx[2 * nq:] == 0)  # fluxes and actuators untouched
