"""Speed of the batched four-magnet frame step (plant.fixed_step.BatchedStep).

Run ``python -m experiments.benchmarks.frame_step [--n 64] [--t 0.2]`` from the
repository root. N frames start at the braking steady state at 20 km/h, nudged along
the asym2 mode (the vibrating regime, where contacts switch), and are stepped with a
2 ms control period (h = 0.1 ms, 20 trapezoidal substeps) with random per-frame source
voltages (±10 % around nominal, new every period, seeded). Reported: simulated
frame-seconds per CPU-second (``time.process_time``, median of 3) of the batch, and of
the same N frames stepped one by one (N single-frame steppers, the baseline in the same
run); the batch's rows equal the single runs bit for bit (checked). The load
(``os.getloadavg``) is printed beside the numbers.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from plant.fixed_step import BatchedStep
from plant.frame.linear_modes import mode_nudge
from plant.frame.model import frame_model
from plant.frame.steady import frame_steady_state
from plant.presets import preset
from plant.units import kmh_to_ms


def _run(steppers, X0, U_all, P, n_steps):
    X = [x.copy() for x in X0]
    c0 = time.process_time()
    for k in range(n_steps):
        for i, st in enumerate(steppers):
            X[i] = st.step(X[i], U_all[k][i], P)
    return time.process_time() - c0, X


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark and print it."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--t", type=float, default=0.2, help="simulated seconds per frame")
    ap.add_argument("--h", type=float, default=1e-4)
    args = ap.parse_args(argv)
    p = preset("thesis-ch5-frame").replace(v=kmh_to_ms(20.0))
    m = frame_model("original", p)
    op = frame_steady_state(m, p)
    x0 = op.x + mode_nudge(m, op, "asym2", 1e-4)
    dt, n = 2e-3, args.n
    n_steps = round(args.t / dt)
    rng = np.random.default_rng(0)
    U_all = op.u[0] * (1 + 0.1 * rng.uniform(-1, 1, (n_steps, n, 1)))
    X0 = np.tile(x0, (n, 1))
    BatchedStep(m, dt=dt, h=args.h).step(X0[:1], U_all[0][:1], op.p)  # compile outside
    load0 = os.getloadavg()[0]
    batch_cpu, single_cpu = [], []
    for _ in range(3):
        st = BatchedStep(m, dt=dt, h=args.h)
        c, Xb = _run([st], [X0], U_all[:, None, :, :].reshape(n_steps, 1, n, 1), op.p,
                     n_steps)
        batch_cpu.append(c)
    for _ in range(3):
        singles = [BatchedStep(m, dt=dt, h=args.h) for _ in range(n)]
        c, Xs = _run(singles, list(X0), U_all, op.p, n_steps)
        single_cpu.append(c)
    equal = all(np.array_equal(Xb[0][i], Xs[i]) for i in range(n))
    fs = n * args.t
    out = {"n": n, "t": args.t, "h": args.h, "load_start": load0,
           "load_end": os.getloadavg()[0],
           "batch_frame_s_per_cpu_s": fs / float(np.median(batch_cpu)),
           "single_frame_s_per_cpu_s": fs / float(np.median(single_cpu)),
           "bit_identical": equal}
    print(f"load average {load0:.1f} (start) / {out['load_end']:.1f} (end) on "
          f"{os.cpu_count()} cores")
    print(f"{n} frames, {args.t:g} s each, dt 2 ms, h {args.h:g} s: batch "
          f"{out['batch_frame_s_per_cpu_s']:.2f} frame-s per CPU-s, one by one "
          f"{out['single_frame_s_per_cpu_s']:.2f} "
          f"({out['batch_frame_s_per_cpu_s'] / out['single_frame_s_per_cpu_s']:.2f}x); "
          f"rows equal single runs bit for bit: {equal}")
    return out


if __name__ == "__main__":
    main()
