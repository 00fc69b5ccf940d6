"""Benchmark of the track-brake environments against gymnasium's CartPole-v1 (same run).

Reports, each as a ratio to CartPole-v1 measured in the same process:

- single-magnet env ``step()`` time through ``gymnasium.make`` (target <= 3x CartPole),
- batched vector env time per env-step at 64 envs (target <= 1x CartPole),
- four-magnet-lever env step time (when that model is registered), double-series step,
- PPO environment steps per second on the single-magnet env against PPO on CartPole-v1
  with the same settings (target >= 0.8x),
- the plain-casadi fallback step time (no C compiler) for reference.

Run: ``python experiments/benchmarks/envs.py [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import resource
import sys
import time
from pathlib import Path

# Run as a script, this file's folder comes first on sys.path and its name would shadow
# the ``envs`` package; drop it.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent]

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import envs  # noqa: E402
from envs.vector import TrackBrakeVectorEnv  # noqa: E402

__all__ = ["main"]


def _step_time(env: gym.Env, n: int, action) -> float:
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(n):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            env.reset()
    return (time.perf_counter() - t0) / n


def _best(fn, repeats: int = 3) -> float:
    return min(fn() for _ in range(repeats))


def _ppo_rate(env_id: str, steps: int, seed: int = 0) -> float:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.logger import Logger

    torch.set_num_threads(1)
    venv = make_vec_env(env_id, n_envs=1, seed=seed)
    model = PPO("MlpPolicy", venv, n_steps=512, batch_size=64, n_epochs=4, seed=seed,
                device="cpu", verbose=0)
    model.set_logger(Logger(folder=None, output_formats=[]))  # no SB3-<date> temp folder
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    return steps / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark and print a table; returns the numbers."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer steps")
    args = ap.parse_args(argv)
    n = 20_000 if args.quick else 100_000
    out: dict[str, float] = {}

    cart = gym.make("CartPole-v1")
    out["cartpole_step_us"] = 1e6 * _best(lambda: _step_time(cart, n, 1))

    single = gym.make("mtb/SingleVoltage-v0")
    a0 = np.zeros(1, np.float32)
    out["single_step_us"] = 1e6 * _best(lambda: _step_time(single, n, a0))
    raw = single.unwrapped
    out["single_step_unwrapped_us"] = 1e6 * _best(lambda: _step_time(raw, n, a0))
    double = gym.make("mtb/DoubleVoltage-v0")
    out["double_series_step_us"] = 1e6 * _best(lambda: _step_time(double, n // 2, a0))
    if "mtb/FourVoltage-v0" in envs.ENV_IDS:
        four = gym.make("mtb/FourVoltage-v0")
        out["four_step_us"] = 1e6 * _best(lambda: _step_time(four, n // 2, a0))
    slow = envs.TrackBrakeEnv(use_cc=False)
    out["single_step_casadi_fallback_us"] = 1e6 * _step_time(slow, n // 20, a0)

    n_envs = 64
    vec = TrackBrakeVectorEnv(n_envs, model="single")
    vec.reset(seed=0)
    acts = np.zeros((n_envs, 1), np.float32)
    n_vec = max(n // n_envs, 200) * 4

    def vec_time() -> float:
        t0 = time.perf_counter()
        for _ in range(n_vec):
            vec.step(acts)
        return (time.perf_counter() - t0) / (n_vec * n_envs)

    out["vector64_per_env_step_us"] = 1e6 * _best(vec_time)

    ppo_steps = 4096 if args.quick else 16384
    out["ppo_cartpole_steps_per_s"] = _ppo_rate("CartPole-v1", ppo_steps)
    out["ppo_single_steps_per_s"] = _ppo_rate("mtb/SingleVoltage-v0", ppo_steps)

    out["ratio_single_vs_cartpole"] = out["single_step_us"] / out["cartpole_step_us"]
    out["ratio_vector64_vs_cartpole"] = out["vector64_per_env_step_us"] / out["cartpole_step_us"]
    if "four_step_us" in out:
        out["ratio_four_vs_cartpole"] = out["four_step_us"] / out["cartpole_step_us"]
    out["ratio_ppo_single_vs_cartpole"] = (out["ppo_single_steps_per_s"]
                                           / out["ppo_cartpole_steps_per_s"])
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    out["backend"] = raw.setup.step.backend
    for key, val in out.items():
        print(f"{key:36s} {val:.3f}" if isinstance(val, float) else f"{key:36s} {val}")
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
