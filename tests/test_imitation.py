"""Behaviour cloning of the washout LQR (controllers/rl/imitation.py) and PPO
fine-tuning from an initial actor (controllers/rl/train.py)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs
from controllers.catalogue import actuation_for, design_controller
from controllers.linear_plant import linear_plant
from controllers.lqr import design_lqr
from controllers.rl.export import load_policy
from controllers.rl.imitation import (
    LinearExpert,
    ObsHighpass,
    ScheduledExpert,
    _forward,
    bc_policy,
    dagger,
    fit_mlp,
)
from controllers.rl.policy import env_metadata
from controllers.washout import Washout
from envs.vector import BatchedTrackBrake
from plant.errors import ModelError, ParameterError
from plant.presets import preset
from plant.units import kmh_to_ms

ID = "mtb/SingleVoltage-v1"
KW = {**gym.spec(ID).kwargs, "start_on_limit_cycle": False}


def _setup():
    return envs.TrackBrakeEnv(**KW).setup


def test_expert_equals_the_harness_washout_lqr():
    """The batched expert is Washout(StateFeedback) of controllers/ mapped to actions."""
    s = _setup()
    ex = LinearExpert.design(s, "voltage", v_kmh=20.0, mu_level="mean")
    lp = linear_plant(s.model, s.params.replace(v=kmh_to_ms(20.0), mu_level="mean"))
    c = Washout(design_lqr(lp, "voltage", sample_time=s.config.dt),
                lp.op.x.tolist())
    rng = np.random.default_rng(1)
    X = s.op.x * (1 + 0.05 * rng.standard_normal((30, s.model.n_states)))
    ex.reset(X[:1])
    i = c.input_names.index("u_cmd")
    for k, x in enumerate(X):
        a = ex.act(x[None])[0, 0]
        u = c(k * s.config.dt, x)[i]
        want = np.clip((u - s.cmd_nom_v[0]) / s.cmd_span_v[0], -1, 1)
        assert a == pytest.approx(want, abs=1e-12)
    assert np.any(np.abs(ex.act(X[:3])) > 1e-3)  # the feedback acts


def test_dagger_student_imitates_the_expert_on_sensor_observations():
    s = _setup()
    b = BatchedTrackBrake(4, **KW)
    b.seed([0, 1, 2, 3])
    ex = LinearExpert.design(s, "voltage")
    res = dagger(b, ex, iterations=2, periods=250, epochs=20, seed=0)
    assert [h["beta"] for h in res.history] == [1.0, 0.5]
    assert res.history[-1]["samples"] == 2 * 4 * 250 == len(res.obs)
    assert res.obs.shape[1] == s.n_obs  # sensors, not the state
    pred = _forward(res.layers, res.obs)
    pol = bc_policy(res.layers, env_metadata(ID, KW))
    assert np.allclose(pol.forward(res.obs[:50], np.float64), pred[:50], atol=1e-12)
    # closed loop on an episode not in the data: the student damps the onset
    env = envs.TrackBrakeEnv(**KW)
    vib = {}
    for name, policy in (("open", lambda o: np.zeros(1)), ("student", pol.forward)):
        obs, _ = env.reset(seed=100)
        while True:
            obs, _, term, trunc, info = env.step(np.asarray(policy(obs), np.float32))
            if term or trunc:
                break
        vib[name] = info["contract"]["F_B_vib_rms_rel"]
        assert abs(info["contract"]["F_B_eq_ratio"] - 1) < 0.05 or name == "open"
    assert vib["student"] < 0.3 * vib["open"]


def test_fit_mlp_refuses_mismatched_data():
    with pytest.raises(ParameterError, match="as many observations"):
        fit_mlp(np.zeros((3, 2)), np.zeros((2, 1)))


def test_ppo_starts_from_the_initial_actor_and_critic_warmup_freezes_it(tmp_path):
    from controllers.rl.train import train

    s = _setup()
    rng = np.random.default_rng(0)
    layers = [(0.1 * rng.standard_normal((64, s.n_obs)), np.zeros(64)),
              (0.1 * rng.standard_normal((64, 64)), np.zeros(64)),
              (0.1 * rng.standard_normal((1, 64)), np.zeros(1))]
    init = bc_policy(layers, env_metadata(ID, KW))
    cfg = {"ppo": {"n_steps": 64, "batch_size": 64, "n_epochs": 2, "n_envs": 2,
                   "critic_warmup": 256}}
    r = train("ppo", ID, 256, 0, tmp_path / "frozen", config=cfg,
              env_kwargs={"start_on_limit_cycle": False}, eval_every=0,
              eval_seeds=[5], init_policy=init)
    start = r.evals[0]
    for W, W0 in zip(r.policy.weights, init.weights, strict=True):
        assert np.allclose(W, W0, atol=1e-6)  # float32 copy, not trained
    assert start["mean_return"] == pytest.approx(r.evals[-1]["mean_return"], abs=1e-4)
    cfg["ppo"]["critic_warmup"] = 64
    r2 = train("ppo", ID, 256, 0, tmp_path / "tuned", config=cfg,
               env_kwargs={"start_on_limit_cycle": False}, eval_every=0,
               eval_seeds=[5], init_policy=init)
    assert r2.evals[0]["mean_return"] == pytest.approx(start["mean_return"], abs=1e-4)
    assert not np.allclose(r2.policy.weights[0], init.weights[0], atol=1e-6)
    assert load_policy(tmp_path / "tuned" / "best_policy.json").n_obs == s.n_obs
    bad = bc_policy(layers[1:], {})
    with pytest.raises(ParameterError, match="do not match the PPO actor"):
        train("ppo", ID, 64, 0, tmp_path / "bad", config=cfg, eval_every=0,
              eval_seeds=[5], init_policy=bad)
    assert not (tmp_path / "bad").exists()


def test_loop_sources_on_the_lever_and_double_parallel_in_the_harness():
    assert actuation_for("four-magnet-lever", True) == "both-individual-per-loop"
    ctrl, _lp, model = design_controller("lqr-voltage", "double-parallel",
                                        preset("thesis-ch4"), "const20", loop_sources=True)
    assert {"u_cmd_A", "u_cmd_B"} <= set(model.input_names)
    names = [ctrl.input_names[i] for i in ctrl.controlled]
    assert set(names) == {"u_cmd_A", "u_cmd_B"}
    with pytest.raises(ModelError, match="more than one electrical loop"):
        actuation_for("double-series", True)


@pytest.mark.slow
def test_demo_four_magnet_section_has_a_damping_rl_row(tmp_path):
    """`mtbctl demo --section lever4_control`: the shipped four-magnet policy keeps the
    braking-force contract and reaches >= 90 % of the best model-based reduction on a
    braking run it was not trained on."""
    import csv

    from typer.testing import CliRunner

    from mtbctl.cli import app

    res = CliRunner().invoke(app, ["demo", "--out", str(tmp_path), "--section",
                                   "lever4_control", "--resolution", "0.5", "--quiet"])
    assert res.exit_code == 0, res.output
    with open(tmp_path / "lever4_control.csv") as fh:
        rows = {r["controller"]: r for r in csv.DictReader(fh)}
    rl = [r for k, r in rows.items() if k.startswith("rl-")]
    assert rl, "no shipped four-magnet policy was evaluated"
    none, lqr = rows["none"], rows["lqr-pressure-hp"]
    best = min(rl, key=lambda r: float(r["F_B_vib_rms"]))
    assert abs(float(best["F_B_eq_ratio"]) - 1) <= 0.02
    red = 1 - float(best["F_B_vib_rms"]) / float(none["F_B_vib_rms"])
    red_lqr = 1 - float(lqr["F_B_vib_rms"]) / float(none["F_B_vib_rms"])
    assert red >= 0.9 * red_lqr
    assert "target met" in (tmp_path / "report.md").read_text()


def test_shipped_contract_policies_are_found_per_model_and_preset():
    from mtbctl.report.rl import find_policies, policy_roots

    roots = policy_roots()
    ch4 = [n for n, _ in find_policies(roots, presets=("thesis-ch4",))]
    every = [n for n, _ in find_policies(roots)]
    assert "bc-single-v" in every and "bc-single-v" not in ch4
    assert "ppo-single-voltage-stack4" in ch4
    lever = dict(find_policies(roots, "four-magnet-lever", "pressure-individual"))
    pol = load_policy(lever["bc-lever4-p4"])
    assert pol.meta["algo"] == "BC-DAgger" and pol.n_act == 4
    assert pol.meta["env_kwargs"]["start_on_limit_cycle"] is False
    frame = dict(find_policies(roots, "four-magnet", "pressure-individual"))
    assert load_policy(frame["bc-ppo-frame-p4"]).meta["model"] == "four-magnet"
    sched = load_policy(frame["bc-sched-frame-p4"])
    assert sched.meta["obs_highpass_tau"] == 0.05 and sched.meta["obs_stack"] == 3
    assert sched.n_obs == 3 * len(sched.meta["measurements"]) and sched.n_act == 4
    assert sched.meta["env_kwargs"]["scenario"] == "braking"


# --- privileged teacher and high-passed student features --------------------------------

def _pressure_setup():
    return envs.TrackBrakeEnv(**{**gym.spec("mtb/SinglePressure-v1").kwargs,
                                 "start_on_limit_cycle": False}).setup


def test_scheduled_expert_design_equals_the_local_lqr():
    """At a grid point the privileged teacher's gain is the discrete LQR of that plant."""
    s = _pressure_setup()
    ex = ScheduledExpert.design(s, ez_grid_mm=(0.0,), mu_levels=("mean", "high"),
                                v_grid_kmh=(10.0, 20.0))
    for lvl in ("mean", "high"):
        want = LinearExpert.design(s, "pressure", v_kmh=20.0, mu_level=lvl).K
        np.testing.assert_allclose(ex.gains_for(0.0, lvl)[1], want, rtol=1e-8,
                                   atol=1e-12 * np.abs(want).max())
    assert not np.allclose(ex.gains["mean"], ex.gains["high"])  # mu level matters


def test_scheduled_expert_interpolates_and_is_the_washout_feedback():
    s = _pressure_setup()
    n_x = s.model.n_states
    rng = np.random.default_rng(0)
    K = rng.standard_normal((2, 3, 1, n_x))  # (e_z, v, n_a, n_x)
    ez, vg = np.array([0.0, 1e-3]), np.array([2.0, 4.0, 8.0])
    ex = ScheduledExpert(s, ez, vg, {"mean": K})
    np.testing.assert_allclose(ex.gains_for(0.25e-3, "mean"), 0.75 * K[0] + 0.25 * K[1])
    np.testing.assert_array_equal(ex.gains_for(2e-3, "mean"), K[1])  # held beyond
    with pytest.raises(ParameterError, match="mu level 'low'"):
        ex.gains_for(0.0, "low")
    X = s.op.x * (1 + 0.01 * rng.standard_normal((2, n_x)))
    with pytest.raises(ParameterError, match="start"):
        ex.act(X, np.array([3.0, 3.0]))
    ex.start([0, 1], [{"e_z": 0.0, "mu_level": "mean"}, {"e_z": 1e-3, "mu_level": "mean"}])
    ex.reset(X)
    X2 = X * (1 + 1e-4 * rng.standard_normal(X.shape))
    a = ex.act(X2, np.array([3.0, 8.0]))
    # row 0: e_z on the grid, v = 3 m/s halfway between 2 and 4; row 1: grid point
    for i, Kv in enumerate((0.5 * K[0, 0] + 0.5 * K[0, 1], K[1, 2])):
        lin = LinearExpert(s, Kv, s.op.x, s.cmd_nom_v, tau=0.05)
        lin.reset(X[i:i + 1])
        np.testing.assert_allclose(a[i], lin.act(X2[i:i + 1])[0], rtol=1e-12, atol=1e-15)
    with pytest.raises(ParameterError, match="expected"):
        ScheduledExpert(s, ez, vg, {"mean": K[:, :2]})


def _hp_policy(stack: int = 3):
    rng = np.random.default_rng(2)
    meta = env_metadata(ID, KW)
    n = len(meta["measurements"])
    layers = [(0.3 * rng.standard_normal((8, n * stack)), 0.1 * rng.standard_normal(8)),
              (0.3 * rng.standard_normal((1, 8)), np.zeros(1))]
    return bc_policy(layers, {**meta, "obs_stack": stack, "obs_highpass_tau": 0.05}), meta


def test_policy_controller_features_are_the_training_features():
    """The harness controller computes exactly ObsHighpass of the env's observations,
    and a static offset on the measurements does not reach the policy."""
    from controllers.rl.policy import PolicyController

    pol, meta = _hp_policy()
    off, scale = np.asarray(meta["obs_offset"]), np.asarray(meta["obs_scale"])
    rng = np.random.default_rng(3)
    t = np.arange(60) * 2e-3
    Y = off * (1 + 0.02 * np.sin(2 * np.pi * 27.0 * t)[:, None]) + \
        0.01 * scale * rng.standard_normal((60, len(off)))
    c = PolicyController(pol)
    obs = np.clip((Y - off) / scale, -10, 10).astype(np.float32)
    f = ObsHighpass(1, len(off), 2e-3, 0.05, 3, 10.0)
    feats = [f.reset(obs[:1])[0]] + [f.step(obs[k:k + 1])[0] for k in range(1, 60)]
    for k in range(60):
        np.testing.assert_array_equal(c.features(Y[k]), feats[k])
    c2 = PolicyController(pol)
    u = np.array([c2(0.0, y) for y in Y])
    c3 = PolicyController(pol)
    shift = 0.5 * scale  # a new operating point: half a scale unit on every signal
    u_shift = np.array([c3(0.0, y + shift) for y in Y])
    np.testing.assert_allclose(u_shift, u, rtol=0, atol=1e-5 * float(np.max(meta["cmd_span"])))
    assert np.ptp(u[:, c2.controlled[0]]) > 1e-3 * float(np.max(meta["cmd_span"]))
    with pytest.raises(ModelError, match="obs_highpass_tau"):
        PolicyController(bc_policy(pol_layers(pol), {**pol.meta, "obs_highpass_tau": -1.0}))


def pol_layers(pol):
    return list(zip(pol.weights, pol.biases, strict=True))


def test_dagger_with_highpass_features():
    """DAgger records the high-passed, stacked features (not the raw observations)."""
    s = _setup()
    b = BatchedTrackBrake(2, **KW)
    b.seed([0, 1])
    ex = LinearExpert.design(s, "voltage")
    f = ObsHighpass(2, s.n_obs, s.config.dt, 0.05, 2, s.config.obs_clip)
    res = dagger(b, ex, iterations=1, periods=30, epochs=2, seed=0, features=f)
    assert res.obs.shape == (60, 2 * s.n_obs)
    np.testing.assert_array_equal(res.obs[:2], 0.0)  # the first features of an episode
    assert np.abs(res.obs[2:]).max() > 0
    with pytest.raises(ParameterError, match="tau > 0"):
        ObsHighpass(2, 3, 2e-3, 0.0)


@pytest.mark.slow
def test_frame_envelope_script_quick_run(tmp_path):
    """Every step of experiments/rl/frame_envelope.py on the frame at smoke-test sizes:
    teacher grid, DAgger on braking runs, export with the observation washout, the
    held-out check (harness metric) and the shipped files."""
    from controllers.rl.policy import load_policy_controller
    from experiments.rl import frame_envelope as fe

    rec = fe.train(tmp_path / "out", quick=True)
    assert set(rec["check"]) == {"student", "teacher", "fixed washout LQR"}
    for c in rec["check"].values():
        assert len(c["episodes"]) == len(fe.QUICK.check_seeds)
        assert all(0 < e["vib_rms"] < 1e5 for e in c["episodes"])
        assert 0.9 < c["F_B_eq_ratio_min"] <= c["F_B_eq_ratio_max"] < 1.1
    d = fe.ship(tmp_path / "out", tmp_path / "policies")
    ctrl = load_policy_controller(d / "policy.json")
    assert ctrl.policy.meta["obs_highpass_tau"] == fe.HP_TAU
    assert ctrl.policy.n_obs == fe.STACK * len(ctrl.measurements)
    assert (d / "policy.h").exists() and (d / "summary.json").exists()
    assert "mean / worst" in fe.table(tmp_path / "out")
