"""Benchmark of the track-brake environments against gymnasium's CartPole (same run).

Every figure is CPU time (``time.process_time``), the median of 3 repeats, with random
actions (drawn before the timed loop, the same way for every env), and is reported as a
ratio to a gymnasium baseline measured in the same process:

- env ``step()`` through ``gymnasium.make`` (wrappers included) against CartPole-v1's
  ``step()`` through ``gymnasium.make``: the single-magnet env (``SingleVoltage-v1`` with
  its sensor noise, and noise-free), the four-magnet lever with 4 per-corner cylinders
  (``FourLeverPressure4-v1``) and with 2 converters + 4 cylinders (``FourLeverBoth-v1``);
- the batched vector env per env-step against gymnasium's own numpy
  ``CartPoleVectorEnv`` per env-step, both with ``num_envs`` environments;
- optionally (``--ppo``) PPO environment steps per second on ``FourLeverPressure4-v1``
  against PPO on CartPole-v1 with the same settings.

Targets: single-model step <= 0.7x CartPole-v1, vector per env-step <= 1x
``CartPoleVectorEnv``, four-magnet lever with 4 actuators <= 2x CartPole-v1, PPO
>= 0.8x. Other processes load the machine: the load average is printed beside the
numbers (ratios measured in one run are robust to it, absolute times are not).

Run: ``python experiments/benchmarks/envs.py [--quick] [--ppo] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

# Run as a script, this file's folder comes first on sys.path and its name would shadow
# the ``envs`` package; drop it.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).parent]

import gymnasium as gym  # noqa: E402

from envs.vector import TrackBrakeVectorEnv  # noqa: E402

__all__ = ["main"]


def _median3(fn) -> float:
    return statistics.median(fn() for _ in range(3))


def _step_cpu(env: gym.Env, actions) -> float:
    """CPU seconds per ``step`` over ``actions`` (reset on episode end, not timed
    separately: resets are part of an RL run)."""
    env.reset(seed=0)
    step, reset = env.step, env.reset
    t0 = time.process_time()
    for a in actions:
        _, _, term, trunc, _ = step(a)
        if term or trunc:
            reset()
    return (time.process_time() - t0) / len(actions)


def _vec_cpu(vec, actions) -> float:
    """CPU seconds per env-step of a vector env over ``actions`` (n_steps, N, ...)."""
    vec.reset(seed=0)
    step = vec.step
    t0 = time.process_time()
    for a in actions:
        step(a)
    return (time.process_time() - t0) / (len(actions) * vec.num_envs)


def _random_actions(space: gym.spaces.Space, n: int, seed: int = 0) -> list:
    space.seed(seed)
    return [space.sample() for _ in range(n)]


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
    t0 = time.process_time()
    model.learn(total_timesteps=steps)
    return steps / (time.process_time() - t0)


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark and print a table; returns the numbers."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer steps")
    ap.add_argument("--ppo", action="store_true", help="also PPO steps per second")
    ap.add_argument("--num-envs", type=int, default=64, help="vector env size")
    ap.add_argument("--json", action="store_true", help="print JSON only")
    args = ap.parse_args(argv)
    n = 5_000 if args.quick else 30_000
    out: dict[str, float | str] = {"load_average_1min": os.getloadavg()[0]}

    import warnings

    warnings.filterwarnings("ignore", category=DeprecationWarning)
    cart = gym.make("CartPole-v1")
    cart_acts = _random_actions(cart.action_space, n)
    out["cartpole_step_us"] = 1e6 * _median3(lambda: _step_cpu(cart, cart_acts))
    ids = {
        "single_v1": ("mtb/SingleVoltage-v1", {}),
        "single_v1_noise_free": ("mtb/SingleVoltage-v1", {"sensor_noise": 0.0}),
        "single_v0": ("mtb/SingleVoltage-v0", {}),
        "four_lever_4cyl": ("mtb/FourLeverPressure4-v1", {}),
        "four_lever_2conv_4cyl": ("mtb/FourLeverBoth-v1", {}),
    }
    for key, (env_id, kw) in ids.items():
        env = gym.make(env_id, **kw)
        acts = _random_actions(env.action_space, n)
        out[f"{key}_step_us"] = 1e6 * _median3(lambda e=env, a=acts: _step_cpu(e, a))
        out[f"ratio_{key}_vs_cartpole"] = out[f"{key}_step_us"] / out["cartpole_step_us"]

    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    N = args.num_envs
    n_vec = max(n // N, 50) * 4
    cvec = CartPoleVectorEnv(num_envs=N)
    cvec_acts = _random_actions(cvec.action_space, n_vec)
    out["cartpole_vector_per_env_step_us"] = 1e6 * _median3(lambda: _vec_cpu(cvec, cvec_acts))
    for key, env_id in (("single_v1", "mtb/SingleVoltage-v1"),
                        ("four_lever_4cyl", "mtb/FourLeverPressure4-v1")):
        vec = TrackBrakeVectorEnv(N, **gym.spec(env_id).kwargs)
        acts = _random_actions(vec.action_space, n_vec)
        out[f"vector_{key}_per_env_step_us"] = 1e6 * _median3(
            lambda v=vec, a=acts: _vec_cpu(v, a))
        out[f"ratio_vector_{key}_vs_cartpole_vector"] = (
            out[f"vector_{key}_per_env_step_us"] / out["cartpole_vector_per_env_step_us"])
    out["num_envs"] = N
    if args.ppo:
        steps = 4096 if args.quick else 16384
        out["ppo_cartpole_steps_per_s"] = _ppo_rate("CartPole-v1", steps)
        out["ppo_four_lever_4cyl_steps_per_s"] = _ppo_rate("mtb/FourLeverPressure4-v1", steps)
        out["ratio_ppo_four_lever_vs_cartpole"] = (out["ppo_four_lever_4cyl_steps_per_s"]
                                                   / out["ppo_cartpole_steps_per_s"])
    out["backend"] = gym.make("mtb/SingleVoltage-v1").unwrapped.setup.kernel.backend
    out["load_average_1min_end"] = os.getloadavg()[0]
    if not args.json:
        for key, val in out.items():
            print(f"{key:46s} {val:10.3f}" if isinstance(val, float) else f"{key:46s} {val}")
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
