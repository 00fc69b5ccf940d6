"""Tests of RL training, policy export and the policy controller (controllers/rl/)."""

from __future__ import annotations

import shutil
import subprocess

import gymnasium as gym
import numpy as np
import pytest
import torch

import envs
from controllers.rl.export import from_sb3, load_policy
from controllers.rl.policy import PolicyController, env_metadata, load_policy_controller
from controllers.rl.train import load_hyperparams, train
from plant.control_protocol import Controller
from plant.errors import ParameterError

ENV_ID = "mtb/SingleVoltage-v0"


def _model(algo: str, seed: int = 0, **env_kwargs):
    from stable_baselines3 import PPO, SAC, TD3

    env = gym.make(ENV_ID, **env_kwargs)
    cls = {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]
    model = cls("MlpPolicy", env, seed=seed, device="cpu",
                policy_kwargs={"net_arch": [32, 32]})
    # Spread the weights so that the actions are far from zero and partly saturated.
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in model.policy.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=gen))
    return model


def _obs_batch(n: int = 256) -> np.ndarray:
    return np.random.default_rng(0).uniform(-4, 4, (n, 4)).astype(np.float32)


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_numpy_export_equals_sb3_predict(algo, tmp_path):
    model = _model(algo)
    obs = _obs_batch()
    ref = model.predict(obs, deterministic=True)[0]
    pol = from_sb3(model, meta=env_metadata(ENV_ID, dict(gym.spec(ENV_ID).kwargs)))
    pol.save(tmp_path)
    loaded = load_policy(tmp_path / "policy.json")  # npz loaded with allow_pickle=False
    act = loaded.forward(obs)
    assert np.abs(ref).max() > 0.3  # a non-trivial policy
    np.testing.assert_allclose(act, ref, atol=1e-6, rtol=0)
    np.testing.assert_allclose(loaded.forward(obs[0]), ref[0], atol=1e-6, rtol=0)


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_c_header_compiles_and_agrees(algo, tmp_path):
    model = _model(algo, seed=1)
    pol = from_sb3(model)
    pol.to_c_header(tmp_path / "policy.h")
    obs = _obs_batch(32).astype(np.float64)
    main = tmp_path / "main.c"
    main.write_text(
        '#include <stdio.h>\n#include "policy.h"\n'
        "int main(void) { mtb_policy_real o[MTB_POLICY_N_OBS], a[MTB_POLICY_N_ACT];\n"
        "  double v; while (1) { for (int i = 0; i < MTB_POLICY_N_OBS; ++i) {\n"
        '      if (scanf("%lf", &v) != 1) { return 0; }\n      o[i] = (mtb_policy_real)v; }\n'
        '    mtb_policy_forward(o, a); printf("%.17g\\n", (double)a[0]); } }\n'
    )
    exe = tmp_path / "policy_test"
    subprocess.run(["cc", "-O2", "-Wall", "-Werror", "-std=c99", str(main), "-o", str(exe),
                    "-lm"], check=True, cwd=tmp_path)
    stdin = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in obs)
    out = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True, check=True)
    c_act = np.array([float(v) for v in out.stdout.split()])
    np.testing.assert_allclose(c_act, pol.forward(obs)[:, 0], atol=1e-6)
    np.testing.assert_allclose(c_act, model.predict(obs.astype(np.float32),
                                                    deterministic=True)[0][:, 0], atol=1e-6)


@pytest.mark.parametrize("stack", [1, 4])
def test_policy_controller_reproduces_the_env_command(tmp_path, stack):
    model = _model("ppo", seed=2, obs_stack=stack)
    meta = env_metadata(ENV_ID, {**gym.spec(ENV_ID).kwargs, "obs_stack": stack})
    from_sb3(model, meta=meta).save(tmp_path)
    ctrl = load_policy_controller(tmp_path / "policy.json")
    assert isinstance(ctrl, Controller)
    assert ctrl.measurements == ("F_B", "i", "M_bend", "u_conv")
    assert ctrl.sample_time == pytest.approx(0.002)
    env = gym.make(ENV_ID, obs_stack=stack).unwrapped
    obs, _ = env.reset(seed=0)
    ctrl.reset()
    for _ in range(30):
        y = env.measured()  # the true measured signals at the current state
        np.testing.assert_allclose(ctrl.observation(y), obs[-4:], atol=1e-6)
        u = ctrl(0.0, y)
        a = model.predict(obs, deterministic=True)[0]
        obs, _, _, _, info = env.step(a)
        assert env.setup.model.input_names == ("u_cmd",)
        assert u[0] == pytest.approx(info["cmd"], abs=1e-4)


def test_pressure_policy_controller_commands_p_cmd(tmp_path):
    env_id = "mtb/SinglePressure-v0"
    meta = env_metadata(env_id, dict(gym.spec(env_id).kwargs))
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", gym.make(env_id), seed=0, device="cpu")
    ctrl = PolicyController(from_sb3(model, meta=meta))
    u = ctrl(0.0, np.asarray(meta["obs_offset"]))
    # inputs (u_src, p_cmd): source at its nominal 100 V, pressure near its nominal
    assert u[0] == pytest.approx(100.0)
    assert abs(u[1] - meta["cmd_nom"]) <= meta["cmd_span"]


def test_hyperparams_defaults_and_errors(tmp_path):
    hp = load_hyperparams("ppo")
    assert hp["n_envs"] == 8 and hp["torch_threads"] == 1 and len(hp["eval_seeds"]) == 5
    assert load_hyperparams("sac", {"sac": {"learning_rate": 1e-4}})["learning_rate"] == 1e-4
    with pytest.raises(ParameterError, match="unknown key"):
        load_hyperparams("ppo", {"ppo": {"lr": 1.0}})
    with pytest.raises(ParameterError, match="algorithm 'a2c' is unknown"):
        load_hyperparams("a2c")
    with pytest.raises(ParameterError, match="not registered"):
        train("ppo", "mtb/Nope-v0", 100, 0, tmp_path)


@pytest.mark.slow
def test_short_ppo_training_improves_the_evaluation_return(tmp_path):
    """PPO with the shipped defaults, 16384 steps (~6 s) on the single-magnet voltage
    env started on the limit cycle: the deterministic evaluation on the fixed seeds
    improves over the untrained policy through less vibration (a real learning signal,
    seeded; measured: return -387 -> -272 with seed 0, -393 -> -242 with seed 1)."""
    res = train("ppo", ENV_ID, 16384, seed=0, out=tmp_path, progress=None, eval_every=0)
    before, after = res.untrained, res.final
    assert after["mean_return"] > before["mean_return"] + 0.15 * abs(before["mean_return"])
    assert after["r_vib"] > before["r_vib"]  # less vibration penalty
    assert after["F_B_osc_rms"] < before["F_B_osc_rms"]
    for key in ("curve_csv", "curve_png", "policy", "best_policy", "header", "model",
                "summary", "sb3_log"):
        assert res.files[key].exists(), key
    # SB3's own statistics land in the run folder, not in a temp SB3-<date> folder
    assert "train/value_loss" in res.files["sb3_log"].read_text().splitlines()[0]
    lines = res.files["curve_csv"].read_text().splitlines()
    assert lines[0].startswith("timesteps,") and len(lines) == 3
    # the exported final policy is the trained one
    from stable_baselines3 import PPO

    model = PPO.load(res.files["model"], device="cpu")  # our own file
    obs = _obs_batch(64)
    np.testing.assert_allclose(load_policy(res.files["policy"]).forward(obs),
                               model.predict(obs, deterministic=True)[0], atol=1e-6)


def test_cli_train_json(tmp_path):
    import json

    from typer.testing import CliRunner

    from mtbctl.cli import app

    # the run folder must be new or empty (the data-safety rule): the config lives beside it
    r = CliRunner().invoke(app, ["train", "--algo", "td3", "--steps", "300", "--out",
                                 str(tmp_path / "run"), "--no-progress", "--json", "--env-arg",
                                 "episode_time=0.2", "--config", str(_td3_config(tmp_path))])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output[r.output.index("{"):])
    for key in ("algo", "env_id", "seed", "steps", "train_time_s", "steps_per_s",
                "untrained", "final", "best_return", "files"):
        assert key in data
    assert data["steps"] == 300 and data["final"]["timesteps"] == 300
    assert envs.ENV_IDS[0] == "mtb/TrackBrake-v0"


def _td3_config(tmp_path):
    p = tmp_path / "hp.toml"
    p.write_text("[td3]\nn_envs = 4\nlearning_starts = 100\nbatch_size = 32\n"
                 "[train]\neval_seeds = [1]\n")
    return p


def test_policy_runs_in_the_evaluation_harness(tmp_path):
    """A policy whose action is always 0 commands the nominal input: in the harness
    (controllers/evaluation.py, scenario nominal) it must reproduce the uncontrolled
    baseline's metrics; the harness needs no change (register_policy adds a factory)."""
    from controllers.evaluation import evaluate
    from controllers.rl.policy import register_policy

    model = _model("ppo", seed=3)
    pol = from_sb3(model, meta=env_metadata(ENV_ID, dict(gym.spec(ENV_ID).kwargs)))
    pol.weights[-1][:] = 0.0
    pol.biases[-1][:] = 0.0
    pol.save(tmp_path)
    key = register_policy("zero", tmp_path / "policy.json")
    run = evaluate(key, "nominal", "single", sample_time=0.002, noise=False,
                   speed_range=False)
    m, b = run.metrics, run.baseline
    assert m["F_B_vib_rms"] == pytest.approx(b["F_B_vib_rms"], rel=1e-3)
    assert m["F_B_eq"] == pytest.approx(b["F_B_eq"], rel=1e-4)
    assert m["u_min"] == pytest.approx(100.0) and m["u_max"] == pytest.approx(100.0)


def test_failed_training_leaves_no_folder(tmp_path, monkeypatch):
    """A training run that fails after creating its output folder removes it again."""
    import controllers.rl.train as tr

    def boom(*a, **k):
        raise RuntimeError("simulated failure while building the agent")

    monkeypatch.setattr(tr, "_build", boom)
    out = tmp_path / "run"
    with pytest.raises(RuntimeError, match="simulated failure"):
        tr.train("ppo", "mtb/SingleVoltage-v0", 64, 0, out)
    assert not out.exists()
