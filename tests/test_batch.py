"""Vectorised steady states and linearisations (plant.batch) against the per-point path."""

from __future__ import annotations

import numpy as np
import pytest

from plant.batch import batch_linearize, jit_available, param_grid, params_at
from plant.errors import ParameterError
from plant.linearize import linearize_at
from plant.models import get_model
from plant.params import BrakeParams
from plant.symbolic import PARAM_NAMES, pack_params

MODELS = ("single", "double-series", "double-parallel")


def _per_point(model, grid, k):
    op, ss = linearize_at(model, params_at(grid, k))
    return op, ss


@pytest.mark.parametrize("name", MODELS)
def test_batch_equals_per_point(name):
    """Batch x, A, B equal the robust per-point solver + AD Jacobians to 1e-9."""
    p = BrakeParams()
    m = get_model(name, p)
    grid = param_grid(p, {"C_rot": [0.6, 1.0, 2.3], "k_mu": [-0.05, 0.01], "a": [0.1, 0.2]})
    res = batch_linearize(m, grid.P, grid=grid)
    assert res.ok.all() and not res.redone.any()
    for k in range(grid.n_points):
        op, ss = _per_point(m, grid, k)
        np.testing.assert_allclose(res.x[k], op.x, rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(res.A[k], ss.A, rtol=1e-9, atol=1e-9 * np.abs(ss.A).max())
        np.testing.assert_allclose(res.B[k], ss.B, rtol=1e-9, atol=1e-15)
    lam = res.eigenvalues()
    ref = np.linalg.eigvals(_per_point(m, grid, 5)[1].A)
    np.testing.assert_allclose(np.sort_complex(lam[5]), np.sort_complex(ref), rtol=1e-9)


def test_param_grid_recomputes_derived_defaults():
    """c_x, d_x follow C_rot/D/a unless set; the d_rot axis sets D; cx_ratio sets c_x."""
    p = BrakeParams()
    g = param_grid(p, {"C_rot": [0.5, 2.0], "a": [0.1, 0.15]})
    for k in range(g.n_points):
        np.testing.assert_allclose(g.P[:, k], pack_params(params_at(g, k)), rtol=1e-14)
    ref = p.replace(C_rot=2.0, a=0.1)
    i_cx = PARAM_NAMES.index("c_x")
    i_dx = PARAM_NAMES.index("d_x")
    assert g.P[i_cx, 2] == pytest.approx(ref.c_x_eff, rel=1e-14)
    assert g.P[i_dx, 2] == pytest.approx(ref.d_x_eff, rel=1e-14)
    # user-set c_x stays fixed
    g2 = param_grid(p.replace(c_x=1e5), {"C_rot": [0.5, 2.0]})
    assert np.all(g2.P[i_cx] == 1e5)
    # d_rot axis -> D with d_rot(D) reproduced
    g3 = param_grid(p, {"d_rot": [2.0, 9.0]})
    assert params_at(g3, 1).d_rot == pytest.approx(9.0, rel=1e-12)
    g4 = param_grid(p, {"cx_ratio": [0.5, 2.0]})
    q = params_at(g4, 1)
    assert 2 * q.c_x_eff * q.b**2 / q.c_rot == pytest.approx(2.0, rel=1e-12)


def test_zipped_axes():
    p = BrakeParams()
    g = param_grid(p, {"C_rot": [1.0, 2.0, 3.0], "k_mu": [-0.1, 0.0, 0.1]}, mesh=False)
    assert g.shape == (3,)
    assert g.column("k_mu")[2] == 0.1 and g.column("C_rot")[2] == 3.0


def test_fallback_redoes_unconverged_points():
    """With one unrolled Newton step nothing converges: the per-point solver redoes all."""
    p = BrakeParams()
    m = get_model("single", p)
    g = param_grid(p, {"C_rot": [0.8, 1.6]})
    res = batch_linearize(m, g.P, grid=g, n_newton=1)
    assert res.redone.all() and res.ok.all()
    ref = batch_linearize(m, g.P, grid=g)
    np.testing.assert_allclose(res.A, ref.A, rtol=1e-9)
    # without fallback the points are flagged and NaN
    flagged = batch_linearize(m, g.P, grid=g, n_newton=1, fallback=False)
    assert not flagged.ok.any() and np.isnan(flagged.A).all()


def test_chunks_and_padding_give_the_same_result():
    p = BrakeParams()
    m = get_model("double-series", p)
    g = param_grid(p, {"C_rot": np.linspace(0.5, 3, 7), "k_mu": [-0.02, 0.0]})
    a = batch_linearize(m, g.P, grid=g, chunk=5)
    b = batch_linearize(m, g.P, grid=g, chunk=100)
    np.testing.assert_array_equal(a.A, b.A)


@pytest.mark.skipif(not jit_available(), reason="no C compiler for casadi's JIT")
def test_jit_path_equals_virtual_machine(monkeypatch):
    import plant.batch as batch

    p = BrakeParams()
    m = get_model("single", p)
    g = param_grid(p, {"C_rot": np.linspace(0.5, 3, 40), "k_mu": np.linspace(-0.1, 0.05, 30)})
    monkeypatch.setattr(batch, "JIT_MIN_POINTS", 10)
    a = batch.batch_linearize(m, g.P, grid=g)
    monkeypatch.setenv("MTBCTL_COMPILE", "0")
    b = batch.batch_linearize(m, g.P, grid=g)
    np.testing.assert_allclose(a.A, b.A, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(
    ("axes", "match"),
    [
        ({"nope": [1.0]}, "unknown axis 'nope'.*valid axes are: C_rot"),
        ({"C_rot": [-1.0, 1.0]}, "C_rot.*outside its allowed range"),
        ({"a": [np.nan]}, "non-finite"),
        ({"k_mu": []}, "non-empty"),
        ({"d_rot": [1.0], "D": [0.1]}, "choose one"),
        ({"cx_ratio": [0.0]}, "positive"),
    ],
)
def test_bad_axes(axes, match):
    with pytest.raises(ParameterError, match=match):
        param_grid(BrakeParams(), axes)


def test_bad_matrix_shape():
    with pytest.raises(ParameterError, match="expected"):
        batch_linearize(get_model("single"), np.zeros((3, 4)))
