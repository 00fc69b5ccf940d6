"""The frame's exact Jacobian through its local form (plant.evaluator), the batched Newton
on active columns and the compiled stability map, against casadi's virtual machine."""

import numpy as np
import pytest

from plant import compiled
from plant.evaluator import ModelEvaluator, evaluator, local_form
from plant.units import kmh_to_ms

needs_cc = pytest.mark.skipif(not compiled.enabled(), reason="no C compiler")


def _frame(design="original", v_kmh=20.0):
    from plant.frame.model import frame_model
    from plant.frame.steady import frame_steady_state
    from plant.presets import preset

    p = preset("thesis-ch5-frame").replace(v=kmh_to_ms(v_kmh))
    m = frame_model(design, p)
    return m, frame_steady_state(m, p)


def _states(op, n, seed, rel=1e-3):
    rng = np.random.default_rng(seed)
    scale = np.maximum(np.abs(op.x), 1e-7)
    return np.ascontiguousarray(op.x + rel * scale * rng.standard_normal((n, op.x.size)))


def _check_jacobians(m, op, X):
    ev = evaluator(m)
    J = ev.jac(X, op.u, op.p)
    F = ev.f(X, op.u, op.p)
    for i in range(X.shape[0]):
        f_ref, J_ref = (np.asarray(v) for v in m.f_and_dfdx(X[i], op.u, op.p))
        f_ref = f_ref.ravel()
        # relative to each row's largest entry (rows of very different scales: rates,
        # accelerations, flux rates)
        row = np.maximum(np.abs(J_ref).max(axis=1, keepdims=True), 1e-300)
        assert np.all(np.abs(J[i] - J_ref) <= 1e-12 * row)
        np.testing.assert_allclose(F[i], f_ref, rtol=1e-12, atol=1e-12 * np.abs(f_ref).max())


@needs_cc
def test_structured_jacobian_equals_ad_jacobian():
    """Steady state, small perturbations, and states with contacts lifted (large
    perturbations) at two speeds: df/dx = B (∂y/∂x + ∂y/∂s L) equals the AD Jacobian of
    f to 1e-12 of each row's scale."""
    for v in (40.0, 20.0):
        m, op = _frame(v_kmh=v)
        assert evaluator(m).compiled
        X = np.vstack([op.x[None], _states(op, 2, 1), _states(op, 2, 2, rel=0.3)])
        _check_jacobians(m, op, X)


@needs_cc
@pytest.mark.slow
@pytest.mark.parametrize("design", ["d1", "d2", "d3"])
def test_structured_jacobian_every_design(design):
    m, op = _frame(design)
    _check_jacobians(m, op, np.vstack([op.x[None], _states(op, 2, 3, rel=0.3)]))


def test_vm_fallback_equals_compiled(monkeypatch):
    """Without the compiled library the same local form is evaluated on the VM (numpy
    assembly): the same matrix to round-off."""
    m, op = _frame()
    X = _states(op, 3, 4, rel=0.1)
    J = evaluator(m).jac(X, op.u, op.p)
    monkeypatch.setenv(compiled.SWITCH, "0")
    monkeypatch.setattr(compiled, "_MODEL_LIBS", {})
    import plant.fixed_step as fs

    monkeypatch.setattr(fs._calls, "cache", {})
    monkeypatch.setattr(fs.kernels, "cache", {})
    vm = ModelEvaluator(m)
    assert not vm.compiled
    J_vm = vm.jac(X, op.u, op.p)
    for i in range(X.shape[0]):
        row = np.maximum(np.abs(J_vm[i]).max(axis=1, keepdims=True), 1e-300)
        assert np.all(np.abs(J[i] - J_vm[i]) <= 1e-12 * row)


def test_no_local_form_for_a_composed_model():
    """Actuator states change the state vector: the local form does not describe the
    composition, so the evaluator is None (callers use the model's own functions)."""
    from plant.actuation import actuate

    m, _ = _frame()
    assert local_form(m) is not None
    act = actuate(m)
    assert act.n_states > m.n_states
    assert local_form(act) is None and evaluator(act) is None


@needs_cc
def test_batched_newton_on_active_columns_equals_single_columns():
    """Each column's iterates do not depend on the others (done columns drop out)."""
    from plant.newton import batched_newton
    from plant.symbolic import PARAM_NAMES

    m, op = _frame()
    ev = evaluator(m)
    ne = 5
    P = np.repeat(op.p[:, None], ne, axis=1)
    P[PARAM_NAMES.index("e_z"), :] = np.linspace(0.0, 0.3e-3, ne)
    U = np.full((1, ne), float(op.u[0]))
    X0 = np.repeat(op.x[:, None], ne, axis=1)
    X, ok, J = batched_newton(ev.f_and_jac_columns, X0, U, P, tol=1e-10,
                              f_only=ev.f_columns)
    assert ok.all() and J.shape == (m.n_states, ne * m.n_states)
    for k in range(ne):
        xk, okk, _ = batched_newton(ev.f_and_jac_columns, X0[:, k:k + 1], U[:, k:k + 1],
                                    P[:, k:k + 1], tol=1e-10, f_only=ev.f_columns)
        assert okk[0]
        np.testing.assert_array_equal(xk[:, 0], X[:, k])


@needs_cc
def test_compiled_stability_map_equals_vm_map(monkeypatch):
    """A small speed–e_z map: the same converged points and max Re λ (to round-off of the
    Newton tolerance) with the compiled evaluator and with casadi's mapped functions."""
    import plant.frame.stability_map as smap

    m, op = _frame()
    speeds = kmh_to_ms(np.array([30.0, 26.0, 22.0]))
    ez = np.array([0.0, 0.2e-3, 0.4e-3])
    fast = smap.stability_map(m, op.params, speeds, ez, labels=())
    monkeypatch.setattr(smap, "evaluator", lambda model: None)
    slow = smap.stability_map(m, op.params, speeds, ez, labels=())
    assert np.array_equal(fast["converged"], slow["converged"])
    ok = fast["converged"]
    np.testing.assert_allclose(fast["max_re"][ok], slow["max_re"][ok], rtol=1e-7,
                               atol=1e-7)
    np.testing.assert_allclose(fast["F_B"][ok], slow["F_B"][ok], rtol=1e-9)
