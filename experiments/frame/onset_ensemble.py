"""Onset, envelope and stop-contact loss of the braking run over a seed ensemble.

Thesis 5.3 (Fig. 5.5): activated at 0.5 s, 43.2 km/h → 0 in 7.5 s, vibrations begin at
t ≈ 4 s, v ≈ 20 km/h, largest at 4.5–5.5 s, smaller below 10 km/h. The model is exactly
left/right symmetric, so a single run's onset is set by its asymmetric seed; this script
runs :func:`plant.frame.ensemble.onset_ensemble` (≥ 8 seeds: lateral offsets of the
resting frame 0.1 µm – 1 mm with random sign, plus a 0.01–1 µm asym2 nudge) and prints
median and range of every measure.

Run from the repository root (each member is one 8 s braking run; use ``nice``)::

    python -m experiments.frame.onset_ensemble [--design original] [--n 8] [--seed 0]
        [--set NAME=VALUE ...] [--option NAME=VALUE ...] [--cpu-budget-s 1800]
        [--method trapezoidal|cvodes] [--h 1e-4] [--json out.json]

``--set`` overrides BrakeParams fields of preset ``thesis-ch5-frame``; ``--option`` sets
:class:`plant.frame.model.FrameOptions` fields (physical candidates, docs/frame.md).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from experiments.provenance import git_commit
from plant.atomic_io import atomic_write_json
from plant.frame.ensemble import MEASURES, onset_ensemble, seed_members
from plant.frame.model import frame_model
from plant.presets import preset


def _value(text: str):
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    if text in ("true", "false"):
        return text == "true"
    return text


def _pairs(items: list[str], what: str) -> dict:
    out = {}
    for it in items:
        if "=" not in it:
            raise SystemExit(f"{what} {it!r}: expected NAME=VALUE")
        k, v = it.split("=", 1)
        out[k] = _value(v)
    return out


def main(argv: list[str] | None = None) -> None:
    """Run the ensemble and print the statistics."""
    ap = argparse.ArgumentParser(description="braking-run onset over a seed ensemble")
    ap.add_argument("--design", default="original")
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--cpu-budget-s", type=float, default=math.inf)
    ap.add_argument("--rtol", type=float, default=1e-6, help="CVODES rtol (--method cvodes)")
    ap.add_argument("--method", choices=("trapezoidal", "cvodes"), default="trapezoidal",
                    help="integrator of the braking runs (docs/frame.md, Speed)")
    ap.add_argument("--h", type=float, default=1e-4, help="trapezoidal substep (s)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    p = preset("thesis-ch5-frame").replace(**_pairs(args.set, "--set"))
    opts = _pairs(args.option, "--option")
    m = frame_model(args.design, p, **opts)
    members = seed_members(args.n, args.seed)

    def progress(k: int, n: int) -> None:
        print(f"  member {k}/{n} done", file=sys.stderr, flush=True)

    def save(partial) -> None:
        if args.json is not None:
            doc = partial.as_dict()
            doc.update(design=args.design, set=args.set, options=args.option, seed=args.seed,
                       method=args.method, h=args.h,
                       commit=git_commit())
            atomic_write_json(args.json, doc)

    res = onset_ensemble(m, p, members, cpu_budget_s=args.cpu_budget_s, rtol=args.rtol,
                         method=args.method, h=args.h,
                         progress=progress, on_member=save)
    print(f"{args.design} ({args.method}), {len(res.members)}/{res.n_requested} members, "
          f"{res.cpu_s:.0f} s CPU; set {args.set or '-'}; options {args.option or '-'}")
    print(f"{'y_rest (mm)':>12} {'nudge (um)':>10} {'onset km/h':>10} {'env max kN':>10} "
          f"{'at km/h':>8} {'losses':>6} {'env<10/15-25':>12}")
    for r in res.members:
        print(f"{r['y_rest_m'] * 1e3:12.3g} {r['nudge_m'] * 1e6:10.3g} {r['onset_kmh']:10.1f} "
              f"{r['envelope_max_kN']:10.1f} {r['envelope_max_kmh']:8.1f} "
              f"{r['losses_total']:6.0f} {r['env_ratio_lt10']:12.2f}")
    print(f"{'measure':18} {'median':>9} {'min':>9} {'max':>9} {'n':>3}  unit")
    for k, unit in MEASURES.items():
        s = res.stats[k]
        print(f"{k:18} {s['median']:9.3g} {s['min']:9.3g} {s['max']:9.3g} {s['n']:3d}  {unit}")
    save(res)


if __name__ == "__main__":
    main()
