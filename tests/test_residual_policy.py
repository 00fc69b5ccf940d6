"""Residual policy around the washout LQR (controllers/rl/residual.py)."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from controllers.lqr import StateFeedback
from controllers.rl.residual import (
    GROUPS,
    ResidualController,
    ResidualLQR,
    ResidualRunner,
    classify_states,
    load_residual,
)
from controllers.washout import Washout
from plant.errors import ModelError
from tests.c_program import CC, c_outputs

SHIPPED = Path("controllers/rl/policies/res-lqr-frame-p4/policy.json")
STATES = ("q_a", "q_b", "qd_a", "qd_b", "phi_1", "p_cyl_A", "p_cyl_B", "u_conv")
INPUTS = ("u_cmd", "p_cmd_A", "p_cmd_B")


def _policy(theta=None) -> ResidualLQR:
    rng = np.random.default_rng(3)
    steady = np.array([[0.01, 0.0, 0.0, 0.0, 0.009, 6.8e5, 6.8e5, 120.0],
                       [0.03, 0.0, 0.0, 0.0, 0.004, 6.8e5, 6.8e5, 120.0]])
    group, x_ref = classify_states(STATES, steady, 6.8e5)
    z = np.zeros(len(GROUPS))
    th = {k: z for k in ("alpha", "beta", "gamma", "delta")} | (theta or {})
    return ResidualLQR("t", STATES, 1e3 * rng.standard_normal((2, len(STATES))), group,
                       x_ref, float(np.exp(-1e-3 / 0.05)), th["alpha"], th["beta"],
                       th["gamma"], th["delta"], 5.5, 5.5, ("p_cmd_A", "p_cmd_B"),
                       np.array([6.8e5, 6.8e5]), INPUTS, np.array([120.0, 6.8e5, 6.8e5]),
                       1e-3)


def _theta(seed=0) -> dict:
    rng = np.random.default_rng(seed)
    c = np.array([g in ("pos0", "vel", "pcyl") for g in GROUPS], float)
    return {"alpha": 0.3 * rng.standard_normal(6), "beta": 0.3 * rng.standard_normal(6),
            "gamma": c * rng.standard_normal(6), "delta": c * 0.3 * rng.standard_normal(6)}


def _inputs(pol: ResidualLQR, n: int = 12, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x0 = np.array([0.02, 0.0, 0.0, 0.0, 0.008, 6.8e5, 6.8e5, 120.0])
    scale = np.maximum(np.abs(x0), 1e-3) * 1e-2
    return np.array([np.r_[x0 + scale * rng.standard_normal(len(x0)), 4 + 3 * rng.random()]
                     for _ in range(n)])


def test_classify_states_groups():
    pol = _policy()
    assert [GROUPS[g] for g in pol.group] == ["pos", "pos0", "vel", "vel", "flux", "pcyl",
                                               "pcyl", "other"]
    assert pol.x_ref.tolist() == [0, 0, 0, 0, 0, 6.8e5, 6.8e5, 0]
    with pytest.raises(ModelError, match="operating points"):
        classify_states(STATES, np.zeros((1, len(STATES))), 1.0)


def test_zero_residual_is_the_washout_lqr_exactly():
    pol = _policy()
    x_op = np.array([0.02, 0.0, 0.0, 0.0, 0.008, 6.8e5, 6.8e5, 120.0])
    sf = StateFeedback(pol.K, x_op, pol.u_nom, (1, 2), STATES, INPUTS, 1e-3)
    wash = Washout(sf, x_op, tau=0.05)
    rc = ResidualController(pol)
    for y in _inputs(pol):
        np.testing.assert_array_equal(rc(0.0, y), wash(0.0, y[:-1]))


def test_gamma_one_feeds_a_group_back_without_washout():
    g1 = np.array([1.0 if g == "vel" else 0.0 for g in GROUPS])
    pol = _policy({"gamma": g1})
    run = ResidualRunner(pol, 1)
    ys = _inputs(pol)
    z = ys[0, :-1].copy()
    vel = pol.group == GROUPS.index("vel")
    for y in ys:
        x = y[:-1]
        e = np.where(vel, x - pol.x_ref, x - z)
        np.testing.assert_allclose(run.step(y[None])[0], -pol.K @ e, rtol=1e-12, atol=1e-9)
        z = pol.washout_a * z + (1 - pol.washout_a) * x


def test_static_command_stays_nominal_at_any_steady_state():
    """At a constant measurement whose offset-free signals sit at their steady values,
    every residual returns to the nominal command (the braking-force contract)."""
    pol = _policy(_theta(2))
    rc = ResidualController(pol)
    y = np.array([0.05, 0.0, 0.0, 0.0, 0.003, 6.8e5, 6.8e5, 121.0, 3.0])
    for _ in range(4000):
        u = rc(0.0, y)
    np.testing.assert_allclose(u, pol.u_nom, atol=1e-6 * 6.8e5)


def test_rows_with_their_own_theta_equal_single_policies():
    pols = [_policy(_theta(s)) for s in (4, 5)]
    th = {k: np.array([p.theta[k] for p in pols]) for k in ("alpha", "beta", "gamma",
                                                           "delta")}
    run = ResidualRunner(pols[0], 2)
    singles = [ResidualRunner(p, 1) for p in pols]
    for y in _inputs(pols[0]):
        both = run.step(np.array([y, y]), th)
        for i, s in enumerate(singles):
            np.testing.assert_allclose(both[i], s.step(y[None])[0], rtol=1e-13)


def test_json_mat_round_trip(tmp_path):
    from scipy.io import loadmat

    pol = _policy(_theta(6))
    files = pol.save(tmp_path)
    back = load_residual(files["json"])
    a, b = ResidualController(pol), ResidualController(back)
    for y in _inputs(pol):
        np.testing.assert_array_equal(a(0.0, y), b(0.0, y))
    m = loadmat(files["mat"])
    np.testing.assert_array_equal(m["K"], pol.K)
    np.testing.assert_array_equal(m["gamma"].ravel(), pol.gamma)
    assert json.loads(str(m["metadata_json"][0]))["name"] == "t"


def test_bad_inputs_are_refused(tmp_path):
    pol = _policy()
    d = pol.to_dict()
    with pytest.raises(ModelError, match="K has shape"):
        ResidualLQR.from_dict({**d, "K": [[1.0]]})
    with pytest.raises(ModelError, match="known steady value"):
        ResidualLQR.from_dict({**d, "gamma": [1.0, 0, 0, 0, 0, 0]})
    with pytest.raises(ModelError, match="not finite"):
        ResidualLQR.from_dict({**d, "alpha": [np.nan, 0, 0, 0, 0, 0]})
    with pytest.raises(ModelError, match="format"):
        ResidualLQR.from_dict({**d, "format": "x"})
    with pytest.raises(ModelError, match="not inputs"):
        ResidualLQR.from_dict({**d, "commands": ["p_cmd_X", "p_cmd_B"]})
    (tmp_path / "bad.json").write_text("[1, 2]")
    with pytest.raises(ModelError, match="JSON object"):
        load_residual(tmp_path / "bad.json")
    with pytest.raises(ModelError, match="not inputs of the model"):
        ResidualController(pol, ("u_cmd", "p_cmd_A"))


@pytest.mark.skipif(CC is None, reason="no C compiler")
@pytest.mark.parametrize("which", ["synthetic", "shipped"])
def test_c_header_compiles_and_matches(tmp_path, which):
    if which == "shipped":
        if not SHIPPED.exists():
            pytest.skip("no shipped residual policy")
        pol = load_residual(SHIPPED)
        rng = np.random.default_rng(8)
        x = np.asarray(pol.x_ref) + 1e-4 * rng.standard_normal(len(pol.state_names))
        ys = np.array([np.r_[x + 1e-5 * rng.standard_normal(len(x)), 6 + rng.random()]
                       for _ in range(10)])
    else:
        pol = _policy(_theta(7))
        ys = _inputs(pol)
    (tmp_path / "p.h").write_text(pol.c_header("pol"))
    u_c = c_outputs(tmp_path / "p.h", "pol", len(pol.measurements), len(pol.input_names), ys)
    rc = ResidualController(pol)
    u_py = np.array([rc(0.0, y) for y in ys])
    np.testing.assert_allclose(u_c, u_py, rtol=1e-12, atol=1e-6)


def test_register_policy_runs_a_residual_export(tmp_path):
    from controllers import catalogue
    from controllers.rl.policy import register_policy

    pol = _policy(_theta(9))
    files = pol.save(tmp_path)
    key = register_policy("res-test", files["json"])
    try:
        model = SimpleNamespace(state_names=STATES, input_names=INPUTS, name="m")
        lp = SimpleNamespace(op=SimpleNamespace(u=np.array([120.0, 6.8e5, 6.8e5])))
        c = catalogue.CONTROLLERS[key](lp, model, None, 1e-3)
        assert isinstance(c, ResidualController)
        assert c.measurements == (*STATES, "v_vcl") and c.sample_time == 1e-3
        y = _inputs(pol)[0]
        np.testing.assert_array_equal(c(0.0, y), ResidualController(pol)(0.0, y))
        other = SimpleNamespace(state_names=STATES[:-1], input_names=INPUTS, name="m")
        with pytest.raises(ModelError, match="not states"):
            catalogue.CONTROLLERS[key](lp, other, None, 1e-3)
    finally:
        catalogue.CONTROLLERS.pop(key, None)


def test_linear_form_of_zero_residual_equals_the_washout_lqr():
    """controllers.closed_loop sees the zero residual as exactly the washout LQR, and a
    gamma = 1 group as fed back without washout (frozen speed)."""
    from controllers.closed_loop import controller_lti

    pol = _policy()
    x_op = np.array([0.02, 0.0, 0.0, 0.0, 0.008, 6.8e5, 6.8e5, 120.0])
    sf = StateFeedback(pol.K, x_op, pol.u_nom, (1, 2), STATES, INPUTS, 1e-3)
    plant = SimpleNamespace(params=SimpleNamespace(v=4.0))
    a = controller_lti(ResidualController(pol), plant, 1e-3)
    b = controller_lti(Washout(sf, x_op, tau=0.05), plant, 1e-3)
    for m, n in zip(a[:4], b[:4]):
        np.testing.assert_allclose(m, n, rtol=1e-14, atol=0)
    assert tuple(a[4]) == STATES and tuple(a[5]) == (1, 2)
    vel = np.array([1.0 if g == "vel" else 0.0 for g in GROUPS])
    _, _, Cc, Dc, _, _ = controller_lti(ResidualController(_policy({"gamma": vel})),
                                        plant, 1e-3)
    cols = pol.group == GROUPS.index("vel")
    np.testing.assert_allclose(Cc[:, cols], 0.0)  # no washout memory in the velocity part
    np.testing.assert_allclose(Dc, -pol.K)


def test_frame_checks_are_extra_frame_scenarios():
    from controllers.scenarios import FRAME_CHECKS, FRAME_ENVELOPE, SCENARIOS

    assert not set(FRAME_CHECKS) & set(FRAME_ENVELOPE)
    decels = {SCENARIOS[n].decel for n in FRAME_CHECKS}
    assert {1.2, 1.6, 2.0} <= decels
    assert all(SCENARIOS[n].family == "frame" and SCENARIOS[n].start == "mode"
               for n in FRAME_CHECKS)
    assert SCENARIOS["frame-check-ez000-low"].e_z == 0.0


@pytest.mark.slow
def test_zero_residual_of_the_shipped_policy_is_its_washout_lqr_in_the_harness(tmp_path):
    """In the harness (states and the speed sensor through the simulator's measurement
    path) the shipped policy with its residual set to zero runs the washout LQR with its
    gains (to round-off: the two sum in another order); the trained residual keeps the
    braking-force contract on that run. (The reference is a washout LQR built from the
    policy's own K: the harness' Bryson design on the frame is ill-conditioned, its K
    moves by a third with the BLAS thread count, docs/envs.md.)"""
    from controllers import catalogue
    from controllers.evaluation import evaluate
    from controllers.rl.policy import register_policy

    pol = load_residual(SHIPPED)
    zero = pol.with_theta({k: 0.0 * v for k, v in pol.theta.items()}, name="zero")
    tau = -pol.sample_time / np.log(pol.washout_a)

    def washout_lqr(lp, model, p, Ts):
        y_op = [lp.op.outputs[n] for n in pol.state_names]
        ctl = [list(model.input_names).index(c) for c in pol.commands]
        sf = StateFeedback(pol.K, y_op, lp.op.u, ctl, pol.state_names, model.input_names,
                           pol.sample_time)
        return Washout(sf, y_op, tau=tau)

    keys = [register_policy("zero-test", zero.save(tmp_path)["json"]),
            register_policy("res-test", SHIPPED), "washout-lqr-test"]
    catalogue.CONTROLLERS["washout-lqr-test"] = washout_lqr
    try:
        # noise-free (the speed sensor is one more noise channel, so noisy draws differ)
        kw = {"seed": 3, "integrator": "trapezoidal", "speed_range": False, "noise": False}
        ref = evaluate("washout-lqr-test", "frame-const20-ez047", "four-magnet", **kw)
        z = evaluate(keys[0], "frame-const20-ez047", "four-magnet", **kw)
        np.testing.assert_allclose(z.sim["F_B"], ref.sim["F_B"], rtol=1e-7)
        r = evaluate(keys[1], "frame-const20-ez047", "four-magnet", **{**kw, "noise": True})
        assert r.metrics["stop_contact_lost_s"] == 0
        assert abs(r.metrics["F_B_eq"] / r.info["F_B_steady"] - 1) < 0.02
    finally:
        for k in keys:
            catalogue.CONTROLLERS.pop(k, None)
