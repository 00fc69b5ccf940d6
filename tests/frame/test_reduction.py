"""Modal reduction: convergence, structure of the reduced matrices, point maps."""

import numpy as np
import pytest

from plant.frame.assembly import assemble_frame
from plant.frame.presets import PRESETS
from plant.frame.reduction import convergence_study, full_modes, reduce_frame, supported_modes

P = PRESETS["thesis-ch5"]
LABELS = ("lateral", "asym1", "sym1", "asym2")


@pytest.fixture(scope="module")
def model():
    return assemble_frame(P.geometry, P.sections)


def test_craig_bampton_converges_below_one_percent(model):
    rows = convergence_study(model, P.supports.springs(), "craig-bampton", (4, 8, 12))
    assert rows[-1]["max_rel_change"] < 0.01
    assert rows[-1]["max_rel_err"] < 0.01
    # with no fixed-interface modes the asym2 frequency is clearly off: the study can fail
    rows0 = convergence_study(model, P.supports.springs(), "craig-bampton", (0,))
    assert rows0[0]["max_rel_err"] > 0.05


def test_free_interface_converges_towards_full_model(model):
    rows = convergence_study(model, P.supports.springs(), "free-interface", (8, 40))
    assert rows[-1]["max_rel_err"] < rows[0]["max_rel_err"]
    assert abs(rows[-1]["f_asym1"] / rows[-2]["f_asym1"] - 1) < 0.01


def test_reduced_matrices_and_maps(model):
    red = reduce_frame(model, "craig-bampton", 8, damping_ratio=0.01)
    assert red.n_q == 20 + 8  # rigid magnets: j1, j2 in y, z + stops
    assert np.allclose(red.Phi.T @ model.M @ red.Phi, np.eye(red.n_q), atol=1e-8)
    assert np.allclose(red.Phi.T @ model.K @ red.Phi, red.K, atol=1e-6 * red.K.max())
    assert np.all(red.omega[:6] == 0) and np.all(red.omega[6:] > 0)
    assert np.allclose(np.diag(red.C), 0.02 * red.omega)
    assert np.allclose(red.point_map("stop_A"), model.point_map("stop_A") @ red.Phi)
    assert red.coordinate_names[:2] == ("q_rb1", "q_rb2") and len(red.coordinate_names) == 28
    assert reduce_frame(model, "craig-bampton", 8, damping_ratio=0.01) is red


def test_reduced_matches_full_for_labelled_modes(model):
    sp = P.supports.springs()
    full = {m.label: m.freq_hz for m in full_modes(model, sp, 12)}
    red = {m.label: m.freq_hz for m in supported_modes(reduce_frame(model, n_modes=12), sp, 12)}
    for lab in LABELS:
        assert red[lab] == pytest.approx(full[lab], rel=0.01)


def test_bad_reduction_inputs(model):
    with pytest.raises(ValueError, match="basis"):
        reduce_frame(model, "guyan")
    with pytest.raises(ValueError, match="n_modes"):
        reduce_frame(model, n_modes=-1)
    with pytest.raises(ValueError, match="damping_ratio"):
        reduce_frame(model, damping_ratio=1.5)
    with pytest.raises(KeyError, match="unknown point"):
        reduce_frame(model, boundary=(("Z1", "y"),))
    with pytest.raises(ValueError, match="rigid-body"):
        reduce_frame(model, boundary=(("A1", "y"),))


def test_point_maps_work_symbolically_in_casadi(model):
    ca = pytest.importorskip("casadi")
    red = reduce_frame(model, n_modes=8)
    q = ca.SX.sym("q", red.n_q)
    maps = red.point_maps(["A1", "stop_C"])
    u_a1 = ca.mtimes(ca.DM(maps["A1"]), q)
    f = ca.Function("u", [q], [u_a1[1]])
    qv = np.linspace(-1.0, 1.0, red.n_q)
    assert float(f(qv)) == pytest.approx(red.direction_map("A1", "y") @ qv)
    assert maps["stop_C"].shape == (6, red.n_q)


@pytest.mark.parametrize("stop_lever", [0.0, 0.05])
def test_design2_stop_position_moves_stop_points(stop_lever):
    from dataclasses import replace

    g = replace(P.geometry, stop_lever=stop_lever)
    m = assemble_frame(g, P.sections)
    node, off = m.points["stop_A"]
    assert (m.node_xyz[node] + off)[1] == pytest.approx(g.rail_y - stop_lever)
    labels = [x.label for x in supported_modes(reduce_frame(m), P.supports.springs(), 6)]
    assert {"lateral", "asym1", "sym1"} <= set(labels)
