"""Vectorised steady states and linearisations (plant.batch) against the per-point path."""

from __future__ import annotations

import numpy as np
import pytest

from plant.batch import batch_linearize, jit_available
from plant.eigen import sign_patterns
from plant.errors import ParameterError
from plant.grid import param_grid, params_at
from plant.linearize import linearize_at
from plant.models import get_model
from plant.params import BrakeParams
from plant.symmetry import decompose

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
    from plant import batch

    p = BrakeParams()
    m = get_model("single", p)
    g = param_grid(p, {"C_rot": np.linspace(0.5, 3, 40), "k_mu": np.linspace(-0.1, 0.05, 30)})
    monkeypatch.setattr(batch, "JIT_MIN_POINTS", 10)
    a = batch.batch_linearize(m, g.P, grid=g)
    monkeypatch.setenv("MTBCTL_COMPILE", "0")
    b = batch.batch_linearize(m, g.P, grid=g)
    np.testing.assert_allclose(a.A, b.A, rtol=1e-12, atol=1e-12)


def test_bad_matrix_shape():
    with pytest.raises(ParameterError, match="expected"):
        batch_linearize(get_model("single"), np.zeros((3, 4)))


def test_bad_options():
    m = get_model("single")
    P = param_grid(BrakeParams(), {"C_rot": [1.0, 2.0]}).P
    with pytest.raises(ValueError, match="full=False needs patterns"):
        batch_linearize(m, P, full=False)
    with pytest.raises(ValueError, match="threads"):
        batch_linearize(m, P, threads=0)
    with pytest.raises(ValueError, match="n_newton"):
        batch_linearize(m, P, n_newton=0)
    with pytest.raises(ParameterError, match="at least one sign pattern"):
        batch_linearize(m, P, patterns={})


@pytest.mark.parametrize("name", ["double-series", "double-parallel"])
def test_pattern_blocks_equal_the_decomposition_of_A(name):
    """Blocks of T A T^T computed in the casadi function equal the numpy decomposition of
    the full matrices; with full=False only the blocks come back."""
    p = BrakeParams()
    m = get_model(name, p)
    pats = sign_patterns(m)
    g = param_grid(p, {"C_rot": [0.7, 2.5], "v": [5.0, 20.0]})
    ref = batch_linearize(m, g.P, grid=g)
    both = batch_linearize(m, g.P, grid=g, patterns=pats)
    only = batch_linearize(m, g.P, grid=g, patterns=pats, full=False)
    np.testing.assert_array_equal(both.A, ref.A)
    assert only.A is None and only.B is None and only.patterns == tuple(pats)
    with pytest.raises(ValueError, match="no full matrices"):
        only.matrices()
    for k in range(g.n_points):
        dec = decompose(ref.A[k], m.magnet_states, pats)
        for i, name_k in enumerate(pats):
            np.testing.assert_allclose(only.blocks[k, i], dec.blocks[name_k], rtol=1e-12,
                                       atol=1e-12 * np.abs(ref.A[k]).max())
    np.testing.assert_array_equal(only.blocks, both.blocks)
    np.testing.assert_allclose(only.residual, ref.residual, rtol=0, atol=1e-12)
    assert ref.residual.max() < 1e-8

