"""Braking manoeuvre from 43.2 km/h (thesis Figs. 5.5/5.6, 6.10) for frame designs.

Run ``python -m experiments.frame.braking_run original,d2 [--plot DIR] [--t-end 8]`` from
the repository root. Prints, per design, the stop-contact losses, the peak-to-peak brake
force at stop A in three speed bands and the left/right correlation of the brake-force
fluctuations, and with ``--plot`` writes ``braking_<design>.png`` (F_B at both stops,
normal forces of magnet A, speed).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from plant.atomic_io import atomic_target
from plant.frame.manoeuvre import braking_manoeuvre
from plant.frame.model import frame_model
from plant.presets import preset


def main(argv: list[str] | None = None) -> None:
    """Run the manoeuvres and print the summaries."""
    ap = argparse.ArgumentParser(description="frame braking manoeuvre")
    ap.add_argument("designs", nargs="?", default="original,d2")
    ap.add_argument("--t-end", type=float, default=8.0)
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--plot", type=Path, default=None)
    args = ap.parse_args(argv)
    p = preset("thesis-ch5-frame")
    for d in args.designs.split(","):
        m = frame_model(d, p)
        c0, w0 = time.process_time(), time.perf_counter()
        res, s = braking_manoeuvre(m, p, t_end=args.t_end, rtol=args.rtol)
        print(f"{d}: {time.perf_counter() - w0:.1f} s wall, {time.process_time() - c0:.1f} s "
              f"CPU; stop-contact losses {s.stop_contact_losses}; F_B_A peak-to-peak (kN) "
              f"{ {k: round(v, 1) for k, v in s.fb_pp_kN.items()} }; left/right "
              f"correlation 15-25 km/h {s.lr_correlation:+.2f}")
        if args.plot is not None:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            args.plot.mkdir(parents=True, exist_ok=True)
            fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
            ax[0].plot(res.t, 3.6 * res["v"])
            ax[0].set_ylabel("v (km/h)")
            ax[1].plot(res.t, res["F_B_A"] / 1e3, lw=0.6, label="F_B,A")
            ax[1].plot(res.t, res["F_B_C"] / 1e3, lw=0.6, label="F_B,C")
            ax[1].set_ylabel("F_B (kN)")
            ax[1].legend()
            for c in ("A1", "A2", "AZG"):
                ax[2].plot(res.t, res[f"F_N_{c}"] / 1e3, lw=0.6, label=c)
            ax[2].set_ylabel("F_N (kN)")
            ax[2].set_xlabel("t (s)")
            ax[2].legend()
            with atomic_target(args.plot / f"braking_{d}.png") as tmp:
                fig.savefig(tmp, dpi=110, format="png")
            plt.close(fig)


if __name__ == "__main__":
    main()
