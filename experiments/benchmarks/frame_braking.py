"""Speed and accuracy of the four-magnet braking run: fast integrator against CVODES.

Run ``python -m experiments.benchmarks.frame_braking [--t-end 8] [--seeds 3]`` from the
repository root. The thesis protocol (``start="activation"``, 43.2 km/h → 0 in 7.5 s,
brake on at 0.5 s) is run for ``--seeds`` seeds: the lateral offset of the resting frame
is ``1 mm × (1 + 1e-6 · seed)`` — the vibrating run is round-off sensitive, so single
trajectories are not comparable and the statistics over the seeds are compared:

- **reference**: CVODES (BDF, exact AD Jacobian on casadi's virtual machine) at a tight
  tolerance (``--ref-rtol``, default 1e-8, atol 1e-3 × rtol);
- **baseline**: the same at the suite's default tolerance of the braking run (rtol 1e-6,
  atol 1e-9) — the path before the compiled integrator;
- **fast**: the compiled trapezoidal integrator (:mod:`plant.fixed_step`, substep
  ``--h``).

Reported per integrator: CPU time of each run (``time.process_time``, the median over
the seeds), the ratio to the baseline, and the statistics onset speed (km/h), envelope
maximum (N RMS), the first stop-contact loss time (s) and the number of stop-contact
losses, as mean ± spread over the seeds, with the fast run's relative deviation from the
reference means. The machine load
(``os.getloadavg``) is printed beside the numbers. ``--json PATH`` writes everything.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from plant.atomic_io import atomic_target
from plant.frame.manoeuvre import braking_manoeuvre
from plant.frame.model import frame_model
from plant.presets import preset


def run(method: str, seed: int, t_end: float, rtol: float, h: float, model, params):
    """One braking run; returns (CPU s, statistics dict)."""
    c0 = time.process_time()
    res, s = braking_manoeuvre(model, params, t_end=t_end, start="activation",
                               y_rest_m=1e-3 * (1 + 1e-6 * seed), method=method,
                               rtol=rtol, atol=1e-3 * rtol, h=h)
    cpu = time.process_time() - c0
    stats = {"onset_kmh": s.onset_kmh, "envelope_max_N": s.envelope_max_N,
             "loss_t": s.stop_loss_t, "losses": sum(s.stop_contact_losses.values()),
             "steps": res.info.get("steps"), "f_evals": res.info.get("f_evals"),
             "jac_evals": res.info.get("jac_evals")}
    return cpu, stats


def main(argv: list[str] | None = None) -> None:
    """Run the reference, baseline and fast runs and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-end", type=float, default=8.0)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--h", type=float, default=1e-4)
    ap.add_argument("--ref-rtol", type=float, default=1e-8)
    ap.add_argument("--only", type=str, default="fast,baseline,reference",
                    help="comma-separated subset of fast, baseline, reference")
    ap.add_argument("--json", type=str, default=None)
    args = ap.parse_args(argv)
    p = preset("thesis-ch5-frame")
    m = frame_model("original", p)
    wanted = set(args.only.split(","))
    if "fast" in wanted:  # compile outside the clock
        braking_manoeuvre(m, p, t_end=0.01, method="trapezoidal")
    plan = [(lbl, meth, tol) for lbl, meth, tol in (
        ("fast", "trapezoidal", 1e-6), ("baseline", "cvodes", 1e-6),
        ("reference", "cvodes", args.ref_rtol)) if lbl in wanted]
    out: dict = {"t_end": args.t_end, "h": args.h, "load_start": os.getloadavg()[0]}
    for label, method, rtol in plan:
        cpus, stats = [], []
        for seed in range(args.seeds):
            c, st = run(method, seed, args.t_end, rtol, args.h, m, p)
            cpus.append(c)
            stats.append(st)
            print(f"{label} seed {seed}: {c:.1f} CPU-s {st}", flush=True)
        out[label] = {"cpu": cpus, "cpu_median": float(np.median(cpus)), "stats": stats}
    out["load_end"] = os.getloadavg()[0]
    print(f"\nload average {out['load_start']:.1f} (start) / {out['load_end']:.1f} (end) "
          f"on {os.cpu_count()} cores; {args.t_end:g} s runs, {args.seeds} seeds")
    keys = ("onset_kmh", "envelope_max_N", "loss_t", "losses")
    ref = out.get("reference")
    for label in [lbl for lbl, _, _ in plan]:
        r = out[label]
        line = f"{label:9s} CPU median {r['cpu_median']:7.1f} s"
        if "baseline" in out and label != "baseline":
            line += f" ({out['baseline']['cpu_median'] / r['cpu_median']:5.1f}x faster)"
        for k in keys:
            v = np.array([s[k] for s in r["stats"]], dtype=float)
            line += f" | {k} {np.nanmean(v):.4g} ± {np.nanstd(v):.2g}"
            if ref is not None and label != "reference":
                rv = np.nanmean([s[k] for s in ref["stats"]])
                d = np.nanmean(v) - rv
                line += f" (ref {rv:.4g}, dev {d:+.3g} = {d / rv:+.2%})"
        print(line)
    if args.json:
        with atomic_target(args.json) as tmp:
            with open(tmp, "w") as fh:
                json.dump(out, fh, indent=1, default=float)


if __name__ == "__main__":
    main()
