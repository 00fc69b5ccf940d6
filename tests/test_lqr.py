"""LQR designs (controllers/lqr.py) on the linearised actuated plant, and the
nonlinear closed loop on Table 4.1 (docs/model_notes.md sanity check)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from controllers.errors import DesignError
from controllers.linear_plant import linear_plant
from controllers.lqr import bryson_weights, design_lqr, lqr_gains, riccati_residual
from plant.params import BrakeParams
from plant.simulate import simulate

P4 = BrakeParams()  # Table 4.1


@pytest.fixture(scope="module")
def lp():
    return linear_plant("single", P4, actuation="both")


@pytest.fixture(scope="module")
def limit_cycle(lp):
    """State on the open-loop limit cycle of Table 4.1 (10 s from a kicked steady state)."""
    x0 = lp.op.x.copy()
    x0[0] += 2e-3
    res = simulate(lp.model, P4, 10.0, x0=x0,
                   inputs=dict(zip(lp.input_names, lp.op.u, strict=True)), dt_out=1e-3)
    return res


def test_open_loop_unstable_at_table_4_1(lp):
    # Thesis 4.2 / docs/model_notes.md: at C_rot = 1 a complex pair with small positive real part.
    ev = np.linalg.eigvals(np.asarray(lp.sys.A))
    osc = ev[np.abs(ev.imag) > 1]
    assert osc.real.max() == pytest.approx(1.29, abs=0.05)
    assert np.abs(osc.imag).max() / (2 * np.pi) == pytest.approx(26.2, abs=0.5)


@pytest.mark.parametrize("ts", [None, 1e-3])
@pytest.mark.parametrize("inputs", ["voltage", "pressure", "both"])
def test_riccati_and_python_control(lp, ts, inputs):
    c = design_lqr(lp, inputs, sample_time=ts)
    d = c.design_info
    assert d["riccati_residual"] < 1e-9
    assert np.all(d["closed_loop_eigenvalues"].real < 0)
    A = np.asarray(lp.sys.A)
    B = np.asarray(lp.sys.B)[:, list(c.controlled)]
    if ts is None:
        K, _, _ = control.lqr(A, B, d["Q"], d["R"])
    else:
        sysd = control.sample_system(control.ss(A, B, np.eye(A.shape[0]), 0), ts, "zoh")
        K, _, _ = control.dlqr(sysd.A, sysd.B, d["Q"], d["R"])
    np.testing.assert_allclose(c.K, K, rtol=1e-10, atol=1e-12 * np.abs(K).max())


def test_bryson_rule(lp):
    w = bryson_weights(lp, ("u_cmd",), rel=1.0)
    assert w.state_scale["alpha"] == pytest.approx(abs(lp.op.state("alpha")))
    assert w.state_scale["phi"] == pytest.approx(abs(lp.op.state("phi")))
    assert w.input_scale["u_cmd"] == pytest.approx(80.0)  # 100 V to the 180 V limit
    assert w.Q[0, 0] == pytest.approx(1 / lp.op.state("alpha") ** 2)
    w10 = bryson_weights(lp, ("u_cmd",), rel=10.0)
    np.testing.assert_allclose(w10.Q, w.Q / 100.0)
    with pytest.raises(DesignError, match="unknown state"):
        bryson_weights(lp, ("u_cmd",), state_scale={"beta": 1.0})


def test_bad_designs(lp):
    n = lp.sys.A.shape[0]
    with pytest.raises(DesignError, match="shape"):
        design_lqr(lp, "voltage", Q=np.eye(n - 1))
    with pytest.raises(DesignError, match="semidefinite"):
        design_lqr(lp, "voltage", Q=-np.eye(n))
    with pytest.raises(DesignError, match="not inputs"):
        design_lqr(lp, "flux")
    # Unusable weights: R must be positive definite.
    with pytest.raises(DesignError, match="positive definite"):
        lqr_gains(np.asarray(lp.sys.A), np.asarray(lp.sys.B)[:, :1], np.eye(n),
                  np.zeros((1, 1)))
    with pytest.raises(DesignError, match="dimensions"):
        lqr_gains(np.asarray(lp.sys.A), np.asarray(lp.sys.B)[:, :1], np.eye(n), np.eye(2))
    # A common supply cannot reach the asymmetric mode of the series double model.
    lp2 = linear_plant("double-series", P4, actuation="both")
    with pytest.raises(DesignError, match="not controllable"):
        design_lqr(lp2, "voltage", sample_time=1e-3)


def test_riccati_residual_detects_wrong_solution(lp):
    c = design_lqr(lp, "voltage")
    A, B = np.asarray(lp.sys.A), np.asarray(lp.sys.B)[:, :1]
    S = c.design_info["result"].S
    assert riccati_residual(A, B, c.design_info["Q"], c.design_info["R"], 1.01 * S) > 1e-3


def test_voltage_lqr_damps_limit_cycle(lp, limit_cycle):
    """docs/model_notes.md: on the Table 4.1 limit cycle the mean brake force is about a quarter
    below its steady value; a Bryson voltage LQR damps it within the converter limits
    and gives the brake force back (mean within 5 % of the steady value)."""
    lc = limit_cycle
    w = lc.t > 8.0
    F_steady = lp.op.outputs["F_B"]
    alpha_lc = 0.5 * np.ptp(lc["alpha"][w])
    assert alpha_lc > 0.02  # a developed limit cycle (0.0245 rad)
    assert lc["F_B"][w].mean() / F_steady == pytest.approx(0.76, abs=0.06)
    c = design_lqr(lp, "voltage", sample_time=1e-3)
    res = simulate(lp.model, P4, 4.0, x0=lc.x[-1], controller=c, dt_out=1e-3)
    late = res.t > 3.0
    assert 0.5 * np.ptp(res["alpha"][late]) < 1e-3 * alpha_lc  # decays, no limit cycle
    assert res["F_B"][late].mean() == pytest.approx(F_steady, rel=0.05)
    u = res["u_cmd"]
    assert u.min() > 0.0 and u.max() < 180.0  # inside the converter limits, no saturation
    assert 40.0 < u.min() and u.max() < 155.0  # cf. docs/model_notes.md "about 55 ... 120 V"
    # Amplitude down by 10x within 1.5 s ("a few seconds").
    k = (res.t > 1.25) & (res.t < 1.5)
    assert 0.5 * np.ptp(res["alpha"][k]) < 0.1 * alpha_lc


def test_four_magnet_lever_needs_individual_cylinders():
    """Four-magnet lever (Tables 5.1/5.3, kappa 0.15, 20 km/h): a common supply and a
    common pressure cannot reach the unstable asymmetric mode; with one cylinder per
    magnet the LQR stabilises every mode."""
    from plant.presets import preset

    p = preset("thesis-ch5-lever4")
    lp = linear_plant("four-magnet-lever", p, actuation="both")
    assert np.linalg.eigvals(np.asarray(lp.sys.A)).real.max() > 0
    with pytest.raises(DesignError, match="not controllable"):
        design_lqr(lp, "both", sample_time=1e-3, margins=False)
    lpi = linear_plant("four-magnet-lever", p, actuation="both-individual")
    assert lpi.input_names == ("u_cmd", "p_cmd_A", "p_cmd_B", "p_cmd_C", "p_cmd_D")
    np.testing.assert_allclose(lpi.op.x[:12], lp.op.x[:12], rtol=1e-9, atol=1e-14)
    c = design_lqr(lpi, "both", sample_time=1e-3, margins=False)
    assert c.design_info["closed_loop_eigenvalues"].real.max() < 0
