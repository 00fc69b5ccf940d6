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
