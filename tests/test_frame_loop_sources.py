"""One DC converter per electrical loop on the four-magnet flexible frame.

``FrameOptions(loop_sources=True)`` (plant/frame/model.py) gives one source voltage
``u_src_<loop>`` per netlist loop; the actuations ``voltage-per-loop`` and
``both-individual-per-loop`` (plant/actuators.py) put one converter on each. Operating
point: the harness design point of the frame scenarios (preset thesis-ch5-frame,
20 km/h, mean mu, e_z = 0.47 mm). Reference numbers are this model's own
(docs/control.md, "Per-loop converters"); the thesis has no active-control numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

from controllers.catalogue import design_controller
from controllers.closed_loop import closed_loop_eigenvalues_s, closed_loop_max_re
from controllers.evaluation import evaluate
from controllers.linear_plant import build_plant, linear_plant, resolve_inputs
from controllers.modal import modal_controllability
from controllers.scenarios import design_params, scenario_by_name
from plant.actuation import actuated_model, input_limits, nominal_input
from plant.errors import ModelError
from plant.frame.model import frame_model
from plant.frame.steady import frame_steady_state
from plant.linearize import linearize
from plant.presets import preset

SC = scenario_by_name("frame-brake-ez045")
BASE = preset("thesis-ch5-frame")
PD = design_params(BASE, SC)  # 20 km/h, mean mu, e_z = 0.47 mm
LOOPS = {"original": ("AD", "BC"), "d3": ("AB", "CD")}


@pytest.mark.parametrize("design", ["original", "d3"])
def test_equal_loop_voltages_are_the_common_source(design):
    m1 = frame_model(design, PD)
    m2 = frame_model(design, PD, loop_sources=True)
    assert m2.input_names == tuple(f"u_src_{lb}" for lb in LOOPS[design])
    op1 = frame_steady_state(m1, PD)
    op2 = frame_steady_state(m2, PD)  # default guess and input: u_src on every loop
    np.testing.assert_array_equal(op2.u, [PD.u_src, PD.u_src])
    np.testing.assert_allclose(op2.x, op1.x, rtol=0, atol=1e-12 * np.abs(op1.x).max())
    # source power: sum of loop voltage x loop current (120 V, 4 coils of 1.5 Ohm...)
    assert op2.outputs["P_el_src"] == pytest.approx(op1.outputs["P_el_src"], rel=1e-12)
    assert op1.outputs["P_el_src"] > 0
    s1, s2 = linearize(m1, op1), linearize(m2, op2)
    A1, A2 = np.asarray(s1.A), np.asarray(s2.A)
    np.testing.assert_allclose(A2, A1, rtol=0, atol=1e-9 * np.abs(A1).max())
    B1, B2 = np.asarray(s1.B)[:, 0], np.asarray(s2.B)
    np.testing.assert_allclose(B2.sum(axis=1), B1, rtol=0, atol=1e-9 * np.abs(B1).max())
    # each loop's source acts only on its own coils' fluxes
    nq = m1.info.n_q
    flux = B2[2 * nq: 2 * nq + 8]
    assert np.all(np.count_nonzero(flux, axis=0) == 4)


def test_per_loop_actuation_names_limits_and_steady_state():
    m = build_plant("four-magnet", PD, "both-individual-per-loop", "d3")
    assert m.input_names == ("u_cmd_AB", "u_cmd_CD", "p_cmd_A", "p_cmd_B", "p_cmd_C",
                             "p_cmd_D")
    assert m.state_names[-6:-4] == ("u_conv_AB", "u_conv_CD")
    assert m.info.actuators.kind == "both-individual-per-loop"
    u0 = nominal_input(m, PD)
    np.testing.assert_array_equal(u0[:2], [PD.u_src, PD.u_src])
    lo, hi = input_limits(m)
    np.testing.assert_array_equal(lo[:2], [0.0, 0.0])
    np.testing.assert_array_equal(hi[:2], [180.0, 180.0])
    # the wrapped steady state = the common-converter plant's, converters at 120 V
    ref = linear_plant("four-magnet", PD, actuation="both-individual", design="d3").op
    op = linear_plant(m, PD).op
    nb = ref.x.size - 5  # base states (the common plant has 1 converter + 4 cylinders)
    np.testing.assert_array_equal(op.x[:nb], ref.x[:nb])
    np.testing.assert_array_equal(op.x[nb:nb + 2], [PD.u_src, PD.u_src])
    assert op.residual < 1e-6
    v = build_plant("four-magnet", PD, "voltage-per-loop", "original")
    assert v.input_names == ("u_cmd_AD", "u_cmd_BC")
    with pytest.raises(ModelError, match="one source voltage per loop"):
        actuated_model(frame_model("d3", PD), "voltage-per-loop")
    with pytest.raises(ModelError, match="one source voltage per loop"):
        actuated_model(frame_model("d3", PD, loop_sources=True), "voltage")
    # the lever models with more than one loop have per-loop converters too
    lever = build_plant("four-magnet-lever", preset("thesis-ch5-lever4"), "voltage-per-loop")
    assert lever.input_names == ("u_cmd_AD", "u_cmd_BC")
    with pytest.raises(ModelError, match="one electrical loop"):
        build_plant("double-series", preset("thesis-ch5"), "voltage-per-loop")


@pytest.fixture(scope="module")
def per_loop_plants():
    return {d: linear_plant("four-magnet", PD, actuation="both-individual-per-loop",
                            design=d) for d in ("original", "d3")}


def test_pbh_voltage_difference_reaches_asym2(per_loop_plants):
    gains = {}
    for d, lp in per_loop_plants.items():
        ins = resolve_inputs(lp, "voltage")
        assert ins == tuple(f"u_cmd_{lb}" for lb in LOOPS[d])
        # common: both loops together (= the common converter's column); diff: left -
        # right (d3) / AD - BC (original), 1 V each way
        combos = {"common": {ins[0]: 1.0, ins[1]: 1.0}, "diff": {ins[0]: 1.0, ins[1]: -1.0}}
        gains[d] = {lbl: g.gains for lbl, g in
                    modal_controllability(lp, ins, combinations=combos).items()}
    d3, orig = gains["d3"]["asym2"], gains["original"]["asym2"]
    # common voltage: left/right symmetric, no asym2 (PBH ~1e-14 vs 1e-4)
    assert d3["common"] < 1e-8 * d3["diff"]
    assert orig["common"] < 1e-8 * d3["diff"]
    # Design 3: the left/right difference reaches asym2 (measured 1.93e-4 m/s per V,
    # of the order of the individual pressures' norm 1.9e-4 per bar)
    assert d3["diff"] == pytest.approx(1.93e-4, rel=0.05)
    # original A+D / B+C: the difference is NOT exactly blind to asym2 (the frame is
    # left/right but not front/rear symmetric: stops at A, C only), but 15x weaker:
    # measured 1.27e-5 m/s per V
    assert orig["diff"] == pytest.approx(1.27e-5, rel=0.1)
    assert orig["diff"] < 0.1 * d3["diff"]
    # sym1 (left/right symmetric): the common voltage reaches it, the difference not
    # (measured 6.4e-5 m/s per V for the common converter, docs/control.md)
    assert d3["diff"] > 0
    g_s = gains["d3"]["sym1"]
    assert g_s["common"] == pytest.approx(6.38e-5, rel=0.05)
    assert g_s["diff"] < 1e-8 * g_s["common"]


def test_d3_per_loop_voltage_lqr_stabilises_over_speed():
    ctrl, lp, model = design_controller("lqr-voltage", "four-magnet", BASE, SC,
                                        design="d3", loop_sources=True)
    assert [lp.input_names[k] for k in ctrl.controlled] == ["u_cmd_AB", "u_cmd_CD"]
    # design point: open-loop D3 asym2 -0.45 1/s; closed loop max Re -3.88 1/s
    assert closed_loop_eigenvalues_s(ctrl, lp).real.max() < -1.0
    # 5-70 km/h, mean mu, e_z 0.47 mm: max Re -1.90 1/s (D3 + common-voltage LQR: -0.42)
    r = closed_loop_max_re(ctrl, model, BASE)
    assert r["max_re_overall"] < -1.0
    assert not r["unstable_v_kmh"]


@pytest.mark.slow
def test_evaluate_short_run_with_loop_sources():
    r = evaluate("design-d3+lqr-voltage-hp", "frame-const20-ez047", "four-magnet",
                 speed_range=False, loop_sources=True)
    assert r.sim.input_names[:2] == ("u_cmd_AB", "u_cmd_CD")
    assert r.info["loop_sources"] is True
    m, b = r.metrics, r.baseline
    # the original passive frame grows from the 0.1 mm asym2 nudge (1054 N RMS in
    # 0.5 s); D3 + the loop-voltage difference damps it
    assert m["F_B_vib_rms"] < 0.4 * b["F_B_vib_rms"]
    assert m["stop_contact_lost_s"] == 0.0
    # the two loop commands move oppositely around 120 V, inside [0, 180] V
    u = r.sim.u[:, :2] - 120.0
    assert np.corrcoef(u[:, 0], u[:, 1])[0, 1] < -0.5
    assert 0.0 < m["u_min"] < 120.0 < m["u_max"] < 180.0
    with pytest.raises(ModelError, match="loop_sources"):
        evaluate("lqr-voltage", "const20", "single", speed_range=False, loop_sources=True)
