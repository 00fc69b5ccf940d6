"""Off-policy training from a cloned policy (controllers/rl/offpolicy.py, train.py)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401
from controllers.rl.export import from_sb3, load_policy
from controllers.rl.imitation import bc_policy
from controllers.rl.offpolicy import WarmConfig, torch_policy, warm_class
from controllers.rl.policy import env_metadata
from controllers.rl.train import train
from envs.vector import make_sb3_vec_env
from plant.errors import ParameterError

ID = "mtb/SingleVoltage-v1"
KW = {"start_on_limit_cycle": False}


@pytest.fixture(autouse=True)
def _one_torch_thread():
    # as train() does: on a shared 2-core machine more threads make small MLPs 10x slower
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _clone(n_obs: int, seed: int = 0, gain: float = 0.3):
    """A small tanh MLP policy standing in for a DAgger clone (actions of ~0.1)."""
    rng = np.random.default_rng(seed)
    layers = [(gain * rng.standard_normal((64, n_obs)), np.zeros(64)),
              (gain * rng.standard_normal((64, 64)), np.zeros(64)),
              (0.1 * gain * rng.standard_normal((1, 64)), np.zeros(1))]
    return bc_policy(layers, env_metadata(ID, {**gym.spec(ID).kwargs, **KW}))


def _n_obs() -> int:
    shape = gym.make(ID, **KW).observation_space.shape
    assert shape is not None
    return int(shape[0])


@pytest.mark.parametrize("algo", ["td3", "sac"])
def test_warm_up_acts_with_the_clone_and_pretraining_copies_it(algo):
    import torch

    init = _clone(_n_obs())
    venv = make_sb3_vec_env(4, seed=0, **{**gym.spec(ID).kwargs, **KW})
    model = warm_class(algo)("MlpPolicy", venv, learning_starts=400, batch_size=64,
                             buffer_size=2000, seed=0, device="cpu",
                             policy_kwargs={"net_arch": [64, 64]})
    cfg = WarmConfig(bc_pretrain_steps=300, critic_warmup=10_000, warmup_noise_std=0.05)
    model.set_warm_start(init, cfg, seed=0)
    model.learn(400)  # warm-up only: no update yet
    rb = model.replay_buffer
    obs = rb.observations[:100].reshape(-1, init.n_obs)
    act = rb.actions[:100].reshape(-1, 1)
    dev = act - init.forward(obs)
    # the behaviour is the clone plus the warm-up noise, not uniform random actions
    assert abs(float(np.std(dev)) - 0.05) < 0.01 and abs(float(np.mean(dev))) < 0.01
    model.learn(64, reset_num_timesteps=False)  # first update: pre-training
    assert model.warm_log["pretrain_mse"] < 0.1 * float(np.mean(init.forward(obs) ** 2))
    pol = from_sb3(model)
    ref = torch_policy(init, venv.action_space.low, venv.action_space.high)
    np.testing.assert_allclose(ref(torch.as_tensor(obs[:20])).numpy()[:, 0],
                               init.forward(obs[:20])[:, 0], atol=1e-6)
    err = pol.forward(obs) - init.forward(obs)
    assert float(np.sqrt(np.mean(err ** 2))) < 0.3 * float(np.sqrt(np.mean(
        init.forward(obs) ** 2)))
    before = [W.copy() for W in pol.weights]
    model.learn(128, reset_num_timesteps=False)  # critic warm-up: the actor is frozen
    for W, W0 in zip(from_sb3(model).weights, before, strict=True):
        np.testing.assert_array_equal(W, W0)
    with pytest.raises(ParameterError, match="observations"):
        model.set_warm_start(_clone(3), cfg)


def test_warm_td3_beats_scratch_at_equal_budget_and_exports(tmp_path):
    """A tiny budget: from scratch TD3 is still far from a damping policy (at 2048 steps
    it trades the brake force for less vibration, return about -700 against the
    clone's -6); warm-started from a clone it keeps the clone's damping (the curve
    starts at the clone), and the
    trained policy is exported pickle-free and reloads as SB3's TD3."""
    from stable_baselines3 import TD3

    from controllers.rl.imitation import LinearExpert, dagger
    from envs.vector import BatchedTrackBrake

    kw = {**gym.spec(ID).kwargs, **KW}
    batch = BatchedTrackBrake(8, **kw)
    batch.seed(list(range(8)))
    res = dagger(batch, LinearExpert.design(batch.setup, "voltage"), iterations=3,
                 periods=250, epochs=10, seed=0)
    clone = bc_policy(res.layers, env_metadata(ID, kw))
    cfg = {"td3": {"learning_starts": 512, "batch_size": 64, "bc_pretrain_steps": 300,
                   "critic_warmup": 512, "action_noise_std": 0.02}}
    runs = {}
    for name, init in (("scratch", None), ("warm", clone)):
        runs[name] = train("td3", ID, 2048, 0, tmp_path / name, config=cfg, env_kwargs=KW,
                           eval_every=0, eval_seeds=[7, 8], init_policy=init)
    warm, scratch = runs["warm"], runs["scratch"]
    clone_ret = warm.evals[0]["mean_return"]
    assert warm.evals[0]["timesteps"] == 0
    # returns are negative: scratch ends far below the clone, warm stays near it and at
    # the demanded mean force
    assert scratch.final["mean_return"] < 10 * clone_ret
    assert warm.final["mean_return"] > 1.5 * clone_ret
    assert abs(warm.final["F_B_mean"] / warm.final["F_B_ref"] - 1) < 0.03
    pol = load_policy(tmp_path / "warm" / "policy.json")
    model = TD3.load(tmp_path / "warm" / "model.zip", device="cpu")
    obs = np.random.default_rng(0).uniform(-2, 2, (64, pol.n_obs)).astype(np.float32)
    np.testing.assert_allclose(pol.forward(obs), model.predict(obs, deterministic=True)[0],
                               atol=1e-6)
    assert (tmp_path / "warm" / "policy.h").exists()


def test_cli_train_from_an_initial_policy(tmp_path):
    import json

    from typer.testing import CliRunner

    from controllers.rl.evaluate import evaluate_policy
    from mtbctl.cli import app

    init = _clone(_n_obs())
    init.save(tmp_path / "clone")
    hp = tmp_path / "hp.toml"
    hp.write_text("[td3]\nn_envs = 4\nlearning_starts = 128\nbatch_size = 32\n"
                  "bc_pretrain_steps = 50\ncritic_warmup = 64\n[train]\neval_seeds = [3]\n")
    args = ["train", "--algo", "td3", "--env", ID, "--steps", "256", "--out",
            str(tmp_path / "run"), "--no-progress", "--json", "--config", str(hp),
            "--env-arg", "start_on_limit_cycle=false", "--env-arg", "episode_time=0.2"]
    r = CliRunner().invoke(app, [*args, "--init-policy", str(tmp_path / "clone" /
                                                             "policy.json")])
    assert r.exit_code == 0, r.output
    data = json.loads(r.output[r.output.index("{"):])
    want = evaluate_policy(init.forward, ID, [3], {**KW, "episode_time": 0.2})
    assert data["untrained"]["mean_return"] == pytest.approx(want.mean_return, rel=1e-9)
    assert data["steps"] == 256
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["warm_start"]["pretrain_mse"] is not None
    bad = CliRunner().invoke(app, [*args[:-4], "--out", str(tmp_path / "bad"),
                                   "--init-policy", str(tmp_path / "nope.json")])
    assert bad.exit_code == 2


@pytest.mark.slow
def test_lever_loop_voltages_leave_two_unstable_modes_unreachable():
    """The lever model's two loop voltages (either wiring) have no projection on two of
    its four magnet modes, both unstable at 20 km/h: no policy on them can damp the lever;
    the four corner pressures reach every mode."""
    from experiments.rl.offpolicy import lever_loop_pbh

    rows = lever_loop_pbh()
    for env_id in ("mtb/FourLeverVoltage2-v1", "mtb/FourLeverD3Voltage2-v1"):
        mine = [r for r in rows if r["env_id"] == env_id]
        dead = [r for r in mine if r["rel"] < 1e-10]
        assert len(mine) == 4 and len(dead) == 2, mine
        assert any(r["re"] > 0 for r in dead)
        assert all(r["rel"] > 0.1 for r in mine if r not in dead)
    assert all(r["rel"] > 0.1 for r in rows if r["env_id"] == "mtb/FourLeverPressure4-v1")


@pytest.mark.slow
def test_offpolicy_script_runs_resumes_and_reports(tmp_path, capsys):
    import json

    from experiments.rl import offpolicy as script

    args = ["--case", "single-v", "--variant", "td3-warm", "--steps", "256", "--seeds", "0",
            "--out", str(tmp_path / "out"), "--results", str(tmp_path / "res"), "--json",
            "--heldout-seeds", "2"]
    assert script.main(args) == 0
    data = json.loads(capsys.readouterr().out)
    (run,) = data["runs"]
    assert run["variant"] == "td3-warm" and run["steps"] == 256
    clone = script.heldout(script._shipped("single-v").forward, "mtb/SingleVoltage-v1",
                           seeds=[2000])
    held = json.loads((tmp_path / "out" / "single-v" / "heldout.json").read_text())
    assert {"open loop", "washout LQR", "clone", "td3-warm-s0/policy"} <= set(held)
    assert held["washout LQR"]["return"] > held["open loop"]["return"]
    from controllers.rl.evaluate import evaluate_policy

    start = evaluate_policy(script._shipped("single-v").forward, "mtb/SingleVoltage-v1",
                            script.EVAL_SEEDS, script.TRAIN_KWARGS)
    assert run["return_start"] == pytest.approx(start.mean_return, rel=1e-9)
    assert clone["F_B_eq_ratio"] == pytest.approx(1.0, abs=0.02)
    md = (tmp_path / "res" / "offpolicy_runs.md").read_text()
    assert "| single-v | td3-warm | 256 | 1 |" in md and "| single-v | clone |" in md
    assert (tmp_path / "res" / "offpolicy_single-v.png").stat().st_size > 1000
    mtime = (tmp_path / "out" / "single-v" / "td3-warm-s0" / "summary.json").stat().st_mtime
    assert script.main(args) == 0  # resumes: nothing is retrained
    assert (tmp_path / "out" / "single-v" / "td3-warm-s0" /
            "summary.json").stat().st_mtime == mtime


@pytest.mark.parametrize("name", ["sac-bc-single-v", "sac-bc-lever4-p4"])
def test_shipped_off_policy_policies_compile_agree_and_keep_the_contract(name, tmp_path):
    """The shipped SAC policies (warm-started from the clones): the C header compiles and
    equals the numpy forward pass on recorded observations; one held-out episode keeps
    F_B,eq within 2 % of the demand and damps."""
    import shutil
    import subprocess
    from pathlib import Path

    d = Path(__file__).resolve().parents[1] / "controllers" / "rl" / "policies" / name
    pol = load_policy(d / "policy.json")
    assert pol.post == "squash" and pol.meta["name"] == name
    env = gym.make(pol.meta["env_id"], **pol.meta["env_kwargs"])
    vib = {}
    recorded = []
    for label, act in (("open", lambda o: np.zeros(pol.n_act)), ("policy", pol.forward)):
        obs, _ = env.reset(seed=2100)
        while True:
            if label == "policy" and len(recorded) < 64:
                recorded.append(obs)
            obs, _, term, trunc, info = env.step(np.asarray(act(obs), np.float32))
            if term or trunc:
                break
        vib[label] = info["contract"]["F_B_vib_rms_rel"]
        if label == "policy":
            assert abs(info["contract"]["F_B_eq_ratio"] - 1) <= 0.02
    assert vib["policy"] < 0.5 * vib["open"]
    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    P = "MTB_" + name.upper().replace("-", "_")
    p = "mtb_" + name.replace("-", "_")
    (tmp_path / "main.c").write_text(
        f'#include <stdio.h>\n#include "{d / "policy.h"}"\n'
        f"int main(void) {{ {p}_real o[{P}_N_OBS], a[{P}_N_ACT]; double v;\n"
        f"  while (1) {{ for (int i = 0; i < {P}_N_OBS; ++i) {{\n"
        '      if (scanf("%lf", &v) != 1) { return 0; }\n'
        f"      o[i] = ({p}_real)v; }}\n    {p}_forward(o, a);\n"
        f'    for (int j = 0; j < {P}_N_ACT; ++j) printf("%.17g\\n", (double)a[j]); }} }}\n')
    exe = tmp_path / "policy_test"
    subprocess.run(["cc", "-O2", "-Wall", "-Werror", "-std=c99", str(tmp_path / "main.c"),
                    "-o", str(exe), "-lm"], check=True)
    obs = np.asarray(recorded, float)
    stdin = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in obs)
    out = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True, check=True)
    c_act = np.array([float(v) for v in out.stdout.split()]).reshape(len(obs), pol.n_act)
    np.testing.assert_allclose(c_act, pol.forward(obs), atol=1e-6)
