"""Braking manoeuvre from 43.2 km/h (thesis Figs. 5.5/5.6, 6.10) for frame designs.

Run from the repository root::

    python -m experiments.frame.braking_run original,d2 [--start activation|steady]
        [--y-rest-mm Y] [--nudge-mm N] [--t-end 8] [--plot DIR]
    python -m experiments.frame.braking_run original --seed-study 0,1e-4,1e-3,1e-2,0.1,1

``--start activation`` (default) is the thesis' protocol (5.3, 6.2.3): brake off and
resting on the rail at t = 0 (1 mm off-centre laterally unless ``--y-rest-mm``), voltage
and cylinder force on at 0.5 s (5 ms ramps), off at 7 s, speed 43.2 km/h -> 0 in 7.5 s.
``--start steady`` starts in the braking steady state nudged by 0.1 mm along asym2 (the
earlier protocol). Prints, per design, the vibration onset (first 0.25 s window whose
brake-force envelope exceeds 0.5 kN RMS), the stop-contact losses (total and per speed
band), the peak-to-peak brake force at stop A per speed band and the left/right
correlation; ``--seed-study`` repeats the activation run for several lateral offsets of
the resting frame (mm) and prints the onset for each; ``--plot`` writes
``braking_<design>.png`` (F_B at both stops with the envelope, normal forces of magnet A,
speed).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from plant.atomic_io import atomic_target
from plant.frame.manoeuvre import braking_manoeuvre, vibration_envelope
from plant.frame.model import frame_model
from plant.presets import preset
from plant.units import ms_to_kmh


def _line(d: str, s, wall: float, cpu: float) -> str:
    pp = {k: round(v, 1) for k, v in s.fb_pp_kN.items()}
    return (f"{d}: {wall:.1f} s wall, {cpu:.1f} s CPU; onset t = {s.onset_t:.2f} s, "
            f"v = {s.onset_kmh:.1f} km/h; max envelope {s.envelope_max_N / 1e3:.2f} kN RMS "
            f"at t = {s.envelope_max_t:.2f} s; stop-contact losses {s.stop_contact_losses} "
            f"by band {s.losses_by_band}; F_B_A peak-to-peak (kN) {pp}; left/right "
            f"correlation 15-25 km/h {s.lr_correlation:+.2f}; inward endpieces first open "
            f"at (s) { {k: round(v, 2) for k, v in s.inward_open_t.items()} }")


def _plot(res, d: str, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    ax[0].plot(res.t, ms_to_kmh(res["v"]))
    ax[0].set_ylabel("v (km/h)")
    ax[1].plot(res.t, res["F_B_A"] / 1e3, lw=0.6, label="F_B,A")
    ax[1].plot(res.t, res["F_B_C"] / 1e3, lw=0.6, label="F_B,C")
    ws, env = vibration_envelope(res.t, res["F_B_A"])
    ax[1].step(ws, env / 1e3, where="post", color="k", lw=1.0, label="envelope A (RMS)")
    ax[1].set_ylabel("F_B (kN)")
    ax[1].legend()
    for c in ("A1", "A2", "AZG"):
        ax[2].plot(res.t, res[f"F_N_{c}"] / 1e3, lw=0.6, label=c)
    ax[2].set_ylabel("F_N (kN)")
    ax[2].set_xlabel("t (s)")
    ax[2].legend()
    with atomic_target(out / f"braking_{d}.png") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def main(argv: list[str] | None = None) -> None:
    """Run the manoeuvres and print the summaries."""
    ap = argparse.ArgumentParser(description="frame braking manoeuvre")
    ap.add_argument("designs", nargs="?", default="original,d2")
    ap.add_argument("--start", choices=("activation", "steady"), default="activation")
    ap.add_argument("--y-rest-mm", type=float, default=None,
                    help="lateral offset of the resting frame (mm; default 1)")
    ap.add_argument("--nudge-mm", type=float, default=None)
    ap.add_argument("--t-end", type=float, default=8.0)
    ap.add_argument("--e-z-mm", type=float, default=None,
                    help="pick-up-welding offset (mm; default the preset's 0.47; thesis "
                    "Fig. 6.10: 0.45, Design 1 0.375)")
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--seed-study", type=str, default=None,
                    help="comma-separated lateral offsets of the resting frame (mm)")
    ap.add_argument("--plot", type=Path, default=None)
    args = ap.parse_args(argv)
    p = preset("thesis-ch5-frame")
    if args.e_z_mm is not None:
        p = p.replace(e_z=args.e_z_mm * 1e-3)
    nudge = None if args.nudge_mm is None else args.nudge_mm * 1e-3
    for d in args.designs.split(","):
        m = frame_model(d, p)
        if args.seed_study:
            print(f"{d}: onset vs lateral offset of the resting frame (activation start)")
            print("  y_rest (mm) | onset t (s) | onset v (km/h) | max env (kN) at t | "
                  "losses A/C (15-25, <10) | F_B,A p-p 15-25 / <10 (kN) | corr")
            for y in (float(s) for s in args.seed_study.split(",")):
                _, s = braking_manoeuvre(m, p, t_end=args.t_end, rtol=args.rtol,
                                         start="activation", y_rest_m=y * 1e-3, nudge_m=nudge)
                lb = s.losses_by_band
                print(f"  {y:g} | {s.onset_t:.2f} | {s.onset_kmh:.1f} | "
                      f"{s.envelope_max_N / 1e3:.1f} at {s.envelope_max_t:.2f} | "
                      f"{lb['15-25']['A']}/{lb['15-25']['C']}, {lb['<10']['A']}/"
                      f"{lb['<10']['C']} | {s.fb_pp_kN['15-25']:.1f} / {s.fb_pp_kN['<10']:.1f}"
                      f" | {s.lr_correlation:+.2f}", flush=True)
            continue
        c0, w0 = time.process_time(), time.perf_counter()
        res, s = braking_manoeuvre(m, p, t_end=args.t_end, rtol=args.rtol, start=args.start,
                                   y_rest_m=None if args.y_rest_mm is None
                                   else args.y_rest_mm * 1e-3, nudge_m=nudge)
        print(_line(d, s, time.perf_counter() - w0, time.process_time() - c0), flush=True)
        if args.plot is not None:
            _plot(res, d, args.plot)


if __name__ == "__main__":
    main()
