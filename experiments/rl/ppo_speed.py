"""PPO training throughput on the four-magnet lever env against CartPole-v1 (one run).

Both trained by stable-baselines3 PPO with the same settings (``MlpPolicy`` 64x64,
``n_envs`` plants in SB3's ``DummyVecEnv`` of ``gymnasium.make`` envs, ``n_steps``,
``batch_size``, ``n_epochs``, one torch thread, CPU), measured in CPU time
(``time.process_time``), median of ``--repeats``; reported as env steps per CPU second
and their ratio (target: lever4 4-actuator env >= 0.8x CartPole). Also the batched
vector env of the project (``envs.make_sb3_vec_env``, one compiled call for all plants),
which is what ``mtbctl train`` uses.

Run: ``nice python -m experiments.rl.ppo_speed [--steps 8192] [--repeats 3]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

ENV_ID = "mtb/FourLeverPressure4-v1"


def ppo_rate(make_venv, steps: int, n_envs: int, seed: int = 0) -> float:
    """Env steps per CPU second of ``PPO.learn(steps)`` on ``make_venv()``."""
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    venv = make_venv()
    model = PPO("MlpPolicy", venv, n_steps=1024 // n_envs, batch_size=256, n_epochs=10,
                seed=seed, device="cpu", verbose=0,
                policy_kwargs={"net_arch": [64, 64]})
    c0 = time.process_time()
    model.learn(steps)
    dt = time.process_time() - c0
    venv.close()
    return steps / dt


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=8192)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--n-envs", type=int, default=8)
    a = ap.parse_args(argv)
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    import envs

    def dummy(env_id):
        return lambda: DummyVecEnv([lambda: gym.make(env_id)] * a.n_envs)

    def batched():
        return envs.make_sb3_vec_env(a.n_envs, seed=0, **gym.spec(ENV_ID).kwargs)

    rates: dict[str, list[float]] = {"cartpole": [], "lever4": [], "lever4_batched": []}
    for _ in range(a.repeats):  # interleaved, so load changes hit all alike
        rates["cartpole"].append(ppo_rate(dummy("CartPole-v1"), a.steps, a.n_envs))
        rates["lever4"].append(ppo_rate(dummy(ENV_ID), a.steps, a.n_envs))
        rates["lever4_batched"].append(ppo_rate(batched, a.steps, a.n_envs))
    med = {k: statistics.median(v) for k, v in rates.items()}
    out = {"steps": a.steps, "repeats": a.repeats, "n_envs": a.n_envs, "env_id": ENV_ID,
           "steps_per_cpu_s": med, "all": rates,
           "ratio_lever4_vs_cartpole": med["lever4"] / med["cartpole"],
           "ratio_lever4_batched_vs_cartpole": med["lever4_batched"] / med["cartpole"],
           "loadavg": os.getloadavg()}
    print(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
    sys.exit(0)
