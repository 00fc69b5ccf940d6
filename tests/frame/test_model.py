"""Tests of the four-magnet frame model (plant/frame/model.py): registry and pipeline,
designs and bad input, mode-count convergence, the vehicle-mass DoF and the modal
damping parameter (thesis ch. 5-6; plant/frame/NOTES.md)."""

from __future__ import annotations

import numpy as np
import pytest

from plant.designs import Design, load_designs, parse_grouping
from plant.errors import ModelError, ParameterError
from plant.frame.linear_modes import frame_modes
from plant.frame.model import frame_model
from plant.frame.steady import frame_steady_state
from plant.linearize import linearize, linearize_at
from plant.models import get_model
from tests.frame._frame_cases import KMH, P, op_at


def test_registry_and_pipeline(models):
    m = get_model("four-magnet", P, "d3")
    assert m is models["d3"]
    assert m.n_states == 2 * m.info.n_q + 8
    assert m.state_names[-8:] == tuple(f"phi_{j}{k}" for j in "ABCD" for k in "12")
    op = op_at(models, "original", 20)
    ss = linearize(models["original"], op, outputs=["F_B_A", "F_B_C", "i_AD", "i_BC"])
    assert ss.nstates == m.n_states
    assert list(ss.output_labels) == ["F_B_A", "F_B_C", "i_AD", "i_BC"]
    # the core pipeline (find_steady_state / linearize_at) delegates to the frame solver
    op2, ss2 = linearize_at(models["original"], P.replace(v=20 * KMH))
    assert np.allclose(op2.x, op.x, rtol=1e-6, atol=1e-9)
    assert ss2.nstates == m.n_states


def test_designs_and_bad_input(tmp_path):
    assert [lp.coils for lp in parse_grouping("A+B, C+D").loops] == [(0, 1), (2, 3)]
    with pytest.raises(ModelError, match="exactly once"):
        parse_grouping("A+B,C")
    with pytest.raises(ModelError, match="magnets A, B, C, D"):
        parse_grouping("A+E,B+C+D")
    with pytest.raises(ModelError, match="unknown"):
        frame_model("no-such-design", P)
    with pytest.raises(ParameterError, match="e_z"):
        P.replace(e_z=-1e-3)
    f = tmp_path / "designs.toml"
    f.write_text('[designs.stiff_d3]\nbase = "d3"\nstiffness_factor = 1.5\n'
                 '[designs.ring]\nnetlist = "A+B+C+D"\n', encoding="utf-8")
    got = load_designs(f)
    assert got["stiff_d3"] == Design("stiff_d3", "user design stiff_d3", "d3", 1.5, 1.0)
    m = frame_model("ring", P)
    assert m.info.netlist == "A+B+C+D" and "i_ABCD" in m.outputs
    bad = tmp_path / "bad.toml"
    bad.write_text('[designs.x]\nlever_factor = -1\n', encoding="utf-8")
    with pytest.raises(ModelError, match="lever_factor"):
        load_designs(bad, register=False)
    with pytest.raises(ModelError, match="does not exist"):
        load_designs(tmp_path / "missing.toml")


def test_mode_count_convergence():
    # Craig-Bampton: 8 vs 12 fixed-interface modes change the labelled frequencies < 1 %.
    p = P.replace(v=20 * KMH)
    out = {}
    for n in (8, 12):
        m = frame_model("original", p, n_modes=n)
        modes = frame_modes(m, frame_steady_state(m, p))
        out[n] = {md.label: md for md in modes}
    for lab in ("lateral", "asym1", "sym1", "asym2"):
        assert out[8][lab].freq_hz == pytest.approx(out[12][lab].freq_hz, rel=0.01)
    assert abs(out[8]["asym2"].re - out[12]["asym2"].re) < 0.05 * abs(out[12]["asym2"].re)


def test_vehicle_dof(models):
    # vehicle-mass DoF: m_veh dv/dt = -F_B at the braking state (prescribed-speed steady
    # state with v_veh = v)
    mv = frame_model("original", P, vehicle_dof=True)
    op = op_at(models, "original", 20)
    x = np.r_[op.x, 20 * KMH]
    xdot = mv.rhs(x, op.u, op.p)
    assert mv.state_names[-1] == "v_veh"
    assert np.abs(xdot[:-1]).max() < 1e-5
    assert xdot[-1] == pytest.approx(-op.outputs["F_B"] / P.m_veh, rel=1e-9)


def test_modal_damping_is_the_parameter_D():
    """The frame's modal damping is BrakeParams.D (Table 5.3), so ``--set D=`` reaches it:
    d(q'')/d(q') changes by exactly -2 omega_i (D2 - D1) on the modal diagonal."""
    from plant.model_info import frame_info
    from plant.symbolic import pack_params

    m = frame_model("original", P)
    info = frame_info(m)
    nq, omega = info.n_q, np.asarray(info.reduced.omega)
    x = np.zeros(m.n_states)
    u = np.full(m.n_inputs, P.u_src)

    def qdd_qd(D):
        A = np.asarray(m.jacobians(x, u, pack_params(P.replace(D=D)))[0])
        return A[nq:2 * nq, nq:2 * nq]

    diff = qdd_qd(0.03) - qdd_qd(0.01)
    np.testing.assert_allclose(diff, np.diag(-2.0 * omega * 0.02), atol=1e-9 * omega.max())
