"""Washout wrapper (controllers/washout.py): running form equals its linear form."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.errors import DesignError
from controllers.lqr import StateFeedback
from controllers.washout import Washout


def _inner(Ts=1e-3):
    K = np.array([[2.0, -1.0, 0.5]])
    return StateFeedback(K, x_op=[1.0, 2.0, 3.0], u_op=[10.0, 5.0], controlled=[0],
                         measurements=["a", "b", "c"], input_names=["u", "p"],
                         sample_time=Ts)


def test_running_washout_equals_linear_form():
    w = Washout(_inner(), y_op=[1.0, 2.0, 3.0], tau=0.02)
    rng = np.random.default_rng(1)
    Y = np.array([1.0, 2.0, 3.0]) + rng.standard_normal((200, 3))
    out = np.array([w(k * 1e-3, y)[0] for k, y in enumerate(Y)])
    # linear form around the first sample (z starts at y_0: bumpless)
    A, B, C, D = w.lti((np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((1, 0)),
                        -np.array([[2.0, -1.0, 0.5]])))
    z = np.zeros(A.shape[0])
    ref = []
    for y in Y:
        dy = y - Y[0]
        ref.append(10.0 + (C @ z + D @ dy)[0])
        z = A @ z + B @ dy
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)
    # a constant offset is washed out: after 10 tau the command returns to u_op
    w.reset()
    for k in range(400):
        u = w(k * 1e-3, np.array([1.5, 2.0, 3.0]) if k else np.array([1.0, 2.0, 3.0]))
    assert abs(u[0] - 10.0) < 1e-6  # 0.5 * 2 * exp(-20) = 2e-9


def test_washout_rejects_bad_input():
    with pytest.raises(DesignError):
        Washout(_inner(None), y_op=[1.0, 2.0, 3.0])
    with pytest.raises(DesignError):
        Washout(_inner(), y_op=[1.0, 2.0])
    with pytest.raises(DesignError):
        Washout(_inner(), y_op=[1.0, 2.0, 3.0], tau=0.0)


def _scheduled(Ts=1e-3):
    from controllers.scheduling import ScheduledController

    K = np.array([[[1.0, 0.0]], [[3.0, -2.0]]])  # gains at 2 and 6 m/s
    return ScheduledController([2.0, 6.0], K, x_op=[[1.0, 2.0], [5.0, 6.0]],
                               u_op=[[10.0], [20.0]], controlled=[0],
                               state_names=["a", "b"], input_names=["u"], sample_time=Ts)


def test_washout_of_scheduled_passes_speed_and_follows_its_gains():
    inner = _scheduled()
    w = Washout(inner, inner.measurement_op(np.array([1.0, 2.0, 2.0])), tau=0.02)
    assert w.passthrough == ("v_vcl",)
    rng = np.random.default_rng(3)
    n = 300
    v = np.linspace(2.0, 6.0, n)
    X = np.column_stack([1.0 + v, 2.0 + v]) + 0.1 * rng.standard_normal((n, 2)) + 0.7
    z = None
    for k in range(n):
        y = np.append(X[k], v[k])
        u = w(k * 1e-3, y)
        z = X[k].copy() if z is None else z
        Kv, _, u_op = inner.gains_at(v[k])
        # u = u_op(v) - K(v) (x - z): the speed is not filtered, the state offset is
        np.testing.assert_allclose(u, u_op - Kv @ (X[k] - z), rtol=0, atol=1e-12)
        z = w.a * z + (1 - w.a) * X[k]
    # the linear form has the states only (the speed is the operating point)
    A, B, C, D = w.lti((np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)),
                        -inner.gains_at(4.0)[0]))
    assert A.shape == (2, 2) and B.shape == (2, 2)
    assert C.shape == (1, 2) and D.shape == (1, 2)


def test_unfiltered_measurements_pass_their_deviation_and_match_the_linear_form():
    from controllers.washout import offset_free_measurements

    names = offset_free_measurements(["a", "b", "c"], [[1.0, 2.0, 3.0], [1.5, 2.0, 3.0]])
    assert names == ("b", "c")  # a moves between the two steady states
    w = Washout(_inner(), y_op=[1.0, 2.0, 3.0], tau=0.02, unfiltered=["b"])
    rng = np.random.default_rng(2)
    Y = np.array([1.0, 2.0, 3.0]) + 0.3 + rng.standard_normal((200, 3))
    out = np.array([w(k * 1e-3, y)[0] for k, y in enumerate(Y)])
    A, B, C, D = w.lti((np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((1, 0)),
                        -np.array([[2.0, -1.0, 0.5]])))
    z, ref = np.zeros(A.shape[0]), []
    for y in Y:
        dy = y - Y[0]
        # b's deviation from the design point, not from its first sample, reaches the law
        ref.append(10.0 + (C @ z + D @ dy)[0] + 1.0 * (Y[0][1] - 2.0))
        z = A @ z + B @ dy
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-12)
    with pytest.raises(DesignError, match="not measured"):
        Washout(_inner(), y_op=[1.0, 2.0, 3.0], unfiltered=["zz"])
    with pytest.raises(DesignError):
        offset_free_measurements(["a"], [[1.0]])
