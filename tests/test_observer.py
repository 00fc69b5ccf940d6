"""Kalman filter and LQG (controllers/observer.py) with realistic, noisy sensors."""

from __future__ import annotations

import control
import numpy as np
import pytest

from controllers.errors import DesignError
from controllers.linear_plant import linear_plant
from controllers.lqr import riccati_residual
from controllers.observer import LQGController, default_measurements, design_kalman, design_lqg
from plant.params import BrakeParams
from plant.sensors import MeasuredController
from plant.simulate import simulate

P4 = BrakeParams()  # Table 4.1


@pytest.fixture(scope="module")
def lp():
    return linear_plant("single", P4, actuation="both")


def test_kalman_gains_equal_python_control(lp):
    kd = design_kalman(lp, ("i", "F_B"), 1e-3)
    L, _, _ = control.dlqe(kd.F, np.eye(kd.F.shape[0]), kd.H, kd.Qn, kd.Rn)
    np.testing.assert_allclose(kd.L, L, rtol=1e-9, atol=1e-12 * np.abs(L).max())
    np.testing.assert_allclose(kd.L, kd.F @ kd.M, rtol=1e-8, atol=1e-10 * np.abs(L).max())
    assert riccati_residual(kd.F.T, kd.H.T, kd.Qn, kd.Rn, kd.P, True) < 1e-9
    assert np.all(np.abs(kd.E) < 1.0)
    # Measurement noise from the sensor defaults: 0.02 A and 10 N.
    np.testing.assert_allclose(np.sqrt(np.diag(kd.Rn)), [0.02, 10.0])


def test_lqg_closed_loop_poles_are_separated(lp):
    c = design_lqg(lp, "voltage")
    assert c.measurements == ("i", "F_B")
    E = c.design_info["closed_loop_eigenvalues"]
    assert np.all(E.real < 0)
    d = c.design_info
    both = np.r_[d["state_feedback_eigenvalues"], d["estimator_eigenvalues"]]
    for e in E:
        assert np.min(np.abs(both - e)) < 1e-6 * max(1.0, abs(e))


def test_bad_observer_input(lp):
    with pytest.raises(DesignError, match="not outputs"):
        design_kalman(lp, ("flux_meter",))
    with pytest.raises(DesignError, match="shape"):
        design_kalman(lp, ("i",), Rn=np.eye(2))
    # The speed alone does not observe the unstable vibration.
    with pytest.raises(DesignError):
        design_kalman(lp, ("v_vcl",))


def test_kalman_converges_from_wrong_initial_state(lp):
    """Noisy current + stop force; the estimate starts 5 mrad and 5 % flux off."""
    c = design_lqg(lp, "voltage")
    x0_hat = np.zeros(lp.sys.A.shape[0])
    x0_hat[0] = 5e-3
    x0_hat[2] = 0.05 * lp.op.state("phi")
    wrong = LQGController(c.K, c.x_op, c.u_op, c.controlled, c.input_names, c.kalman,
                          x0_hat, record=True)
    ctrl = MeasuredController(wrong, seed=2)
    x0 = lp.op.x.copy()
    x0[0] += 2e-3  # true initial kick
    res = simulate(lp.model, P4, 0.5, x0=x0, controller=ctrl, dt_out=1e-3)
    t_h = np.array([t for t, _ in wrong.history])
    xh = np.array([x for _, x in wrong.history])
    xt = np.array([np.interp(t_h, res.t, res.x[:, k]) for k in range(res.x.shape[1])]).T
    err0 = abs(x0_hat[0] + lp.op.x[0] - x0[0])  # 3 mrad at the start
    err = np.abs(xh[:, 0] - xt[:, 0])
    assert err0 == pytest.approx(3e-3)
    assert err[t_h > 0.2].max() < 0.03 * err0  # converged to the noise level
    assert err[t_h > 0.2].max() > 0.0  # noise is present
    assert np.abs(xh[-1, 2] - xt[-1, 2]) < 0.005 * lp.op.state("phi")


def test_lqg_stabilises_limit_cycle_current_and_force_only(lp):
    x0 = lp.op.x.copy()
    x0[0] += 2e-3
    lc = simulate(lp.model, P4, 10.0, x0=x0,
                  inputs=dict(zip(lp.input_names, lp.op.u, strict=True)), dt_out=1e-3)
    amp_lc = 0.5 * np.ptp(lc["alpha"][lc.t > 8])
    c = MeasuredController(design_lqg(lp, "voltage"), seed=0)
    res = simulate(lp.model, P4, 3.0, x0=lc.x[-1], controller=c, dt_out=1e-3)
    late = res.t > 2.5
    assert 0.5 * np.ptp(res["alpha"][late]) < 0.01 * amp_lc
    assert res["F_B"][late].mean() == pytest.approx(lp.op.outputs["F_B"], rel=0.05)
    assert res["u_cmd"].max() < 180.0 and res["u_cmd"].min() > 0.0


def test_default_measurements_double_models():
    lp2 = linear_plant("double-series", P4, actuation="both")
    assert default_measurements(lp2) == ("i_AB", "F_B_A", "F_B_B")
    lp3 = linear_plant("double-parallel", P4, actuation="both")
    assert default_measurements(lp3) == ("i_A", "i_B", "F_B_A", "F_B_B")
