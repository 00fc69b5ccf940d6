"""Nonlinear run of the four-magnet lever at constant speed: which mode saturates.

The original design at 20 km/h (preset ``thesis-ch5-lever4``, kappa = 0.15, regularised
|v| with v_eps = 0.05 m/s), started from the steady state plus 1e-4 rad in each of the
asym1 and asym2 patterns, is integrated for 6 s (cvodes). The pattern amplitudes show
which mode grows into a limit cycle, and the brake force shows its cost. Writes
``limit_cycle.png`` and ``limit_cycle.csv`` (t, pattern coordinates of alpha, F_B,
F_B_A, F_B_C) into ``--out`` (default experiments/lever4/results).

Run: ``python experiments/lever4/limit_cycle.py [--speed-kmh 20] [--design original]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import casadi as ca
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from mtbctl.report.registry import write_csv
from plant.atomic_io import atomic_savefig
from plant.eigen import sign_patterns
from plant.lever4 import four_magnet_lever_model
from plant.operating_point import find_steady_state
from plant.presets import preset
from plant.symmetry import symmetry_transform
from plant.units import kmh_to_ms


def run(out: Path, speed_kmh: float = 20.0, design: str = "original",
        t_end: float = 6.0) -> dict:
    """Integrate, write the files, return amplitudes and brake forces."""
    params = preset("thesis-ch5-lever4").replace(v=kmh_to_ms(speed_kmh))
    model = four_magnet_lever_model(params, design)
    op = find_steady_state(model, params)
    pats = sign_patterns(model)
    x = ca.SX.sym("x", model.n_states)
    ts = np.linspace(0.0, t_end, int(500 * t_end) + 1)
    sim = ca.integrator("sim", "cvodes", {"x": x, "ode": model.f(x, op.u, op.p)}, 0.0, ts,
                        {"abstol": 1e-10, "reltol": 1e-8})
    dx = np.zeros(model.n_states)
    dx[0::3] = 1e-4 * (np.asarray(pats["asym1"]) + np.asarray(pats["asym2"])) / 2.0
    X = np.asarray(sim(x0=op.x + dx)["xf"])
    T = symmetry_transform(model.magnet_states, pats)
    Q = T @ (X - op.x[:, None])
    names = ["F_B", "F_B_A", "F_B_C"]
    h = model.output_fn(names).map(len(ts))
    Y = np.asarray(h(X, np.tile(op.u, (1, len(ts))), np.tile(op.p[:, None], (1, len(ts)))))
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    for k, name in enumerate(pats):
        axes[0].plot(ts, Q[3 * k], label=name, lw=0.8)
    axes[0].set_ylabel("pattern coordinate of alpha (rad)")
    axes[0].legend(fontsize=8, ncols=4)
    axes[0].set_title(f"four-magnet lever, {design}, {speed_kmh:g} km/h, kappa = "
                      f"{params.kappa:g}: nonlinear run")
    for i, name in enumerate(names[1:], start=1):
        axes[1].plot(ts, Y[i], label=name, lw=0.8)
    axes[1].axhline(op.outputs["F_B_A"], color="k", lw=0.6, ls="--", label="steady F_B_A")
    axes[1].set_xlabel("t (s)")
    axes[1].set_ylabel("brake force (N)")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic_savefig(fig, out / "limit_cycle.png", dpi=110)
    plt.close(fig)
    write_csv(out / "limit_cycle.csv",
              ["t_s", *[f"q_alpha_{n}" for n in pats], *names],
              [ts, *[Q[3 * k] for k in range(len(pats))], *Y])
    last = ts >= t_end - 1.0
    return {
        "amplitude_last_s": {n: float(np.abs(Q[3 * k, last]).max())
                             for k, n in enumerate(pats)},
        "F_B_mean_last_s": float(Y[0, last].mean()),
        "F_B_steady": float(op.outputs["F_B"]),
        "F_B_A_min_last_s": float(Y[1, last].min()),
    }


def main() -> None:
    """Command-line entry."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    ap.add_argument("--speed-kmh", type=float, default=20.0)
    ap.add_argument("--design", default="original")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    r = run(args.out, args.speed_kmh, args.design)
    for n, a in r["amplitude_last_s"].items():
        print(f"{n:6s} amplitude in the last second: {a:.3g} rad")
    print(f"mean F_B in the last second {r['F_B_mean_last_s']:.0f} N vs steady "
          f"{r['F_B_steady']:.0f} N ({100 * (r['F_B_mean_last_s'] / r['F_B_steady'] - 1):+.0f} %);"
          f" min F_B_A {r['F_B_A_min_last_s']:.0f} N")


if __name__ == "__main__":
    main()
