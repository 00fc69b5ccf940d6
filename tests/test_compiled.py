"""The one compile cache and switch (plant.compiled) and the compiled model functions."""

import casadi as ca
import numpy as np
import pytest

from plant import compiled
from plant.fixed_step import kernels
from plant.models import get_model
from plant.params import BrakeParams
from plant.symbolic import pack_params

needs_cc = pytest.mark.skipif(not compiled.enabled(), reason="no C compiler")


def _fn(scale: float) -> ca.Function:
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    return ca.Function("toy", [x, p], [scale * ca.sin(x) * p[0] + p[1], ca.dot(x, x)])


@needs_cc
def test_cache_hit_and_rebuild_when_the_model_changes(tmp_path, monkeypatch):
    monkeypatch.setenv("MTBCTL_CACHE", str(tmp_path))
    compiled._LOADED.clear()
    a = compiled.compile_functions([_fn(2.0)], "toy")
    assert a is not None and a.path.parent == tmp_path / "cc" and a.compile_s > 0
    compiled._LOADED.clear()
    again = compiled.compile_functions([_fn(2.0)], "toy")
    assert again.path == a.path and again.compile_s == 0.0  # from the disk cache
    changed = compiled.compile_functions([_fn(3.0)], "toy")
    assert changed.path != a.path and changed.compile_s > 0  # new source, new library
    x, p = np.array([0.1, -0.4, 2.0]), np.array([1.5, 0.2])
    y0, y1 = (np.asarray(v).ravel() for v in changed.function("toy")(x, p))
    r0, r1 = (np.asarray(v).ravel() for v in _fn(3.0)(x, p))
    np.testing.assert_array_equal(y0, r0)
    np.testing.assert_array_equal(y1, r1)
    assert not list((tmp_path / "cc").glob("tmp*"))  # no partial files left behind


@needs_cc
def test_batch_call_equals_single_calls_bit_for_bit(tmp_path, monkeypatch):
    monkeypatch.setenv("MTBCTL_CACHE", str(tmp_path))
    lib = compiled.compile_functions([_fn(1.0)], "toy")
    raw = lib.raw("toy")
    rng = np.random.default_rng(0)
    X = rng.standard_normal((7, 3))
    p = np.array([0.7, -1.0])
    Y0, Y1 = np.empty((7, 3)), np.empty((7, 1))
    raw.bind_batch([X, p], [Y0, Y1])()  # p shared by all rows (stride 0)
    for k in range(7):
        y0, y1 = np.empty(3), np.empty(1)
        raw.bind([X[k].copy(), p], [y0, y1])()
        assert np.array_equal(Y0[k], y0) and np.array_equal(Y1[k], y1)


def test_switch_off_uses_the_virtual_machine(monkeypatch, capsys):
    monkeypatch.setenv(compiled.SWITCH, "0")
    assert not compiled.enabled()
    assert compiled.compile_functions([_fn(1.0)], "toy") is None
    fn = _fn(1.0)
    assert compiled.compile_function(fn) is fn


def test_no_compiler_prints_one_notice(monkeypatch, capsys):
    monkeypatch.setenv("CC", "/nonexistent/cc-for-test")
    monkeypatch.delenv(compiled.SWITCH, raising=False)
    compiled._NOTICED.clear()
    assert compiled.compile_functions([_fn(4.0)], "toy") is None
    assert compiled.compile_functions([_fn(5.0)], "toy") is None
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "virtual machine" in err[0]


def _states(model, params, n, seed):
    from plant.operating_point import find_steady_state

    op = find_steady_state(model, params)
    rng = np.random.default_rng(seed)
    scale = np.maximum(np.abs(op.x), 1e-6)
    X = op.x + 0.02 * scale * rng.standard_normal((n, op.x.size))
    return np.ascontiguousarray(X), op.u, op.p


@needs_cc
@pytest.mark.parametrize("name", ["single", "double-series", "four-magnet-lever"])
def test_compiled_equals_vm_lever_models(name):
    p = BrakeParams()
    m = get_model(name, p)
    X, u, pp = _states(m, p, 4, 1)
    k = kernels(m)
    F = np.empty_like(X)
    k.f(X, u, pp, F)
    J = k.jac(X, u, pp)
    Y = k.h(X, u, pp)
    for i in range(X.shape[0]):
        f_ref = m.rhs(X[i], u, pp)
        J_ref = np.asarray(m.f_and_dfdx(X[i], u, pp)[1])
        y_ref = np.asarray(m.h(X[i], u, pp)).ravel()
        np.testing.assert_allclose(F[i], f_ref, rtol=1e-12, atol=1e-12 * np.abs(f_ref).max())
        np.testing.assert_allclose(J[i], J_ref, rtol=1e-12, atol=1e-12 * np.abs(J_ref).max())
        np.testing.assert_allclose(Y[i], y_ref, rtol=1e-12, atol=1e-12 * np.abs(y_ref).max())


def _frame(design):
    from plant.frame.model import frame_model
    from plant.frame.steady import frame_steady_state
    from plant.presets import preset

    p = preset("thesis-ch5-frame").replace(v=20 / 3.6)
    m = frame_model(design, p)
    op = frame_steady_state(m, p)
    return m, op, pack_params(p)


def _frame_states(op, n, seed):
    rng = np.random.default_rng(seed)
    scale = np.maximum(np.abs(op.x), 1e-7)
    return np.ascontiguousarray(op.x + 1e-3 * scale * rng.standard_normal((n, op.x.size)))


@needs_cc
@pytest.mark.parametrize("design", [
    "original",
    pytest.param("d1", marks=pytest.mark.slow),
    pytest.param("d2", marks=pytest.mark.slow),
    pytest.param("d3", marks=pytest.mark.slow),
])
def test_compiled_frame_rhs_and_outputs_equal_vm(design):
    """Every design in the slow set (each compiles its own library once)."""
    m, op, pp = _frame(design)
    X = _frame_states(op, 3, 2)
    k = kernels(m)
    F = np.empty_like(X)
    k.f(X, op.u, pp, F)
    Y = k.h(X, op.u, pp)
    for i in range(X.shape[0]):
        f_ref = m.rhs(X[i], op.u, pp)
        y_ref = np.asarray(m.h(X[i], op.u, pp)).ravel()
        np.testing.assert_allclose(F[i], f_ref, rtol=1e-12, atol=1e-12 * np.abs(f_ref).max())
        np.testing.assert_allclose(Y[i], y_ref, rtol=1e-12, atol=1e-12 * np.abs(y_ref).max())


@needs_cc
@pytest.mark.slow
@pytest.mark.parametrize("design", ["original", "d1", "d2", "d3"])
def test_compiled_frame_jacobian_equals_vm(design):
    """The frame's AD Jacobian compiled (several minutes of gcc once per design)."""
    m, op, pp = _frame(design)
    X = _frame_states(op, 3, 3)
    J = kernels(m).jac(X, op.u, pp)
    for i in range(X.shape[0]):
        J_ref = np.asarray(m.f_and_dfdx(X[i], op.u, pp)[1])
        np.testing.assert_allclose(J[i], J_ref, rtol=1e-12, atol=1e-12 * np.abs(J_ref).max())
