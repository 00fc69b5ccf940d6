"""Benchmark of the track-brake environments against gymnasium's CartPole (same run).

Every figure is CPU time (``time.process_time``) per step with random actions (drawn
before the timed loop, the same way for every env; episode resets inside the loop are
timed, as they are part of an RL run). Each comparison is **interleaved**: ``--rounds``
rounds (default 5) of one block of the baseline then one block of the candidate, so a
change of machine speed (other jobs, frequency scaling; on the shared 2-core machine
the same loop varies by 2x within seconds) hits both alike; the figures are the medians
over the rounds and the ratio is the median of the per-round ratios. Before timing,
each env runs one untimed block (first-use work such as the per-friction-level steady
state tables of the episodes and the noise blocks; the same for both sides).

Fair comparison: both sides are built by ``gymnasium.make``, so both carry the same
wrapper chain (``TimeLimit(OrderEnforcing(PassiveEnvChecker(env)))``); the ``raw``
figures compare the unwrapped envs (``env.unwrapped``). CartPole-v1's ``step`` checks
``action_space.contains`` and builds a new float32 array; the track-brake ``step``
validates the action's shape and finiteness, runs the compiled control period
(envs/driver.py) and returns a new float32 observation and the full per-step ``info``
dict (CartPole returns an empty one).

- env ``step()``: the single-magnet env (``SingleVoltage-v1`` with its sensor noise, and
  noise-free; ``SingleVoltage-v0``), the four-magnet lever with 4 per-corner cylinders
  (``FourLeverPressure4-v1``) and with 2 converters + 4 cylinders
  (``FourLeverBoth-v1``), each against CartPole-v1;
- the batched vector env (``TrackBrakeVectorEnv``, SAME_STEP auto-reset) per env-step
  against gymnasium's own numpy ``CartPoleVectorEnv`` per env-step, both with
  ``num_envs`` environments;
- optionally (``--ppo``) PPO environment steps per second on ``FourLeverPressure4-v1``
  against PPO on CartPole-v1 with the same settings (``experiments/rl/ppo_speed.py`` is
  the fuller PPO benchmark).

Targets: single-model step <= 0.7x CartPole-v1, vector per env-step <= 1x
``CartPoleVectorEnv``, four-magnet lever with 4 actuators <= 2x CartPole-v1, PPO
>= 0.8x. The load average is printed beside the numbers.

Run: ``python experiments/benchmarks/envs.py [--quick] [--ppo] [--json] [--out FILE]``.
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


def _step_cpu(env: gym.Env, actions) -> float:
    """CPU seconds per ``step`` over ``actions`` (reset on episode end, timed)."""
    step, reset = env.step, env.reset
    t0 = time.process_time()
    for a in actions:
        _, _, term, trunc, _ = step(a)
        if term or trunc:
            reset()
    return (time.process_time() - t0) / len(actions)


def _vec_cpu(vec, actions) -> float:
    """CPU seconds per env-step of a vector env over ``actions`` (n_steps, N, ...)."""
    step = vec.step
    t0 = time.process_time()
    for a in actions:
        step(a)
    return (time.process_time() - t0) / (len(actions) * vec.num_envs)


def _random_actions(space: gym.spaces.Space, n: int, seed: int = 0) -> list:
    space.seed(seed)
    return [space.sample() for _ in range(n)]


def interleaved(base, cand, rounds: int) -> tuple[float, float, float]:
    """``(baseline, candidate, ratio)``: medians over ``rounds`` of alternating timed
    blocks ``base()`` then ``cand()`` (each returns CPU seconds per step), after one
    untimed warm-up block of each; the ratio is the median of the per-round ratios."""
    base()
    cand()
    b, c = [], []
    for _ in range(rounds):
        b.append(base())
        c.append(cand())
    ratio = statistics.median(ci / bi for bi, ci in zip(b, c, strict=True))
    return statistics.median(b), statistics.median(c), ratio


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
    ap.add_argument("--quick", action="store_true", help="fewer steps per block")
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (median)")
    ap.add_argument("--ppo", action="store_true", help="also PPO steps per second")
    ap.add_argument("--num-envs", type=int, default=64, help="vector env size")
    ap.add_argument("--json", action="store_true", help="print JSON only")
    ap.add_argument("--out", type=Path, help="also write the JSON to this file")
    args = ap.parse_args(argv)
    n = 5_000 if args.quick else 20_000
    out: dict[str, float | int | str] = {"load_average_1min": os.getloadavg()[0],
                                         "rounds": args.rounds, "steps_per_block": n}

    import warnings

    warnings.filterwarnings("ignore", category=DeprecationWarning)
    cart = gym.make("CartPole-v1")
    cart_acts = _random_actions(cart.action_space, n)
    cart.reset(seed=0)
    ids = {
        "single_v1": ("mtb/SingleVoltage-v1", {}),
        "single_v1_noise_free": ("mtb/SingleVoltage-v1", {"sensor_noise": 0.0}),
        "single_v0": ("mtb/SingleVoltage-v0", {}),
        "four_lever_4cyl": ("mtb/FourLeverPressure4-v1", {}),
        "four_lever_2conv_4cyl": ("mtb/FourLeverBoth-v1", {}),
    }
    carts = []
    for key, (env_id, kw) in ids.items():
        env = gym.make(env_id, **kw)
        acts = _random_actions(env.action_space, n)
        env.reset(seed=0)
        c, e, r = interleaved(lambda: _step_cpu(cart, cart_acts),
                              lambda e=env, a=acts: _step_cpu(e, a), args.rounds)
        carts.append(c)
        out[f"{key}_step_us"] = 1e6 * e
        out[f"ratio_{key}_vs_cartpole"] = r
        if key in ("single_v1", "four_lever_4cyl"):
            raw = env.unwrapped
            c_raw, e_raw, r_raw = interleaved(
                lambda: _step_cpu(cart.unwrapped, cart_acts),
                lambda e=raw, a=acts: _step_cpu(e, a), args.rounds)
            out[f"raw_{key}_step_us"] = 1e6 * e_raw
            out[f"raw_ratio_{key}_vs_cartpole"] = r_raw
            out.setdefault("raw_cartpole_step_us", 1e6 * c_raw)
    out["cartpole_step_us"] = 1e6 * statistics.median(carts)

    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    N = args.num_envs
    n_vec = max(n // N, 50) * 4
    cvec = CartPoleVectorEnv(num_envs=N)
    cvec_acts = _random_actions(cvec.action_space, n_vec)
    cvec.reset(seed=0)
    cvecs = []
    for key, env_id in (("single_v1", "mtb/SingleVoltage-v1"),
                        ("four_lever_4cyl", "mtb/FourLeverPressure4-v1")):
        vec = TrackBrakeVectorEnv(N, **gym.spec(env_id).kwargs)
        acts = _random_actions(vec.action_space, n_vec)
        vec.reset(seed=0)
        c, v, r = interleaved(lambda: _vec_cpu(cvec, cvec_acts),
                              lambda v=vec, a=acts: _vec_cpu(v, a), args.rounds)
        cvecs.append(c)
        out[f"vector_{key}_per_env_step_us"] = 1e6 * v
        out[f"ratio_vector_{key}_vs_cartpole_vector"] = r
    out["cartpole_vector_per_env_step_us"] = 1e6 * statistics.median(cvecs)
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
    text = json.dumps(out, indent=1)
    print(text)
    if args.out is not None:
        from plant.atomic_io import atomic_write_text

        atomic_write_text(args.out, text + "\n")
    return out


if __name__ == "__main__":
    main()
