"""Robust pressure control over the frame envelope: fixed LQR, scheduling, multi-model, H-inf.

Grid: 5, 10, 20, 30, 50, 70 km/h x mu high/mean/low x e_z 0, 0.47, 0.6, 0.8, 1.0 mm on
the flexible frame (``four-magnet``, preset thesis-ch5-frame, four corner valves), the
linearisations of :func:`controllers.robust.envelope_plants`. Controllers, all discrete
(1 ms, ZOH) on the four pressure commands:

- ``lqr-pressure``: fixed gain at 20 km/h, mean mu, e_z = 0.47 mm (the harness design),
- ``scheduled-pressure``: LQR scheduled over speed on mean mu (controllers/scheduling.py),
- ``robust-pressure``: :func:`controllers.robust.design_multimodel` over the same grid
  (margin 0.3 1/s), starting from the fixed LQR,
- ``hinf-pressure``: :func:`controllers.hinf.design_hinf`, H-infinity state feedback with
  the LQR's weights and the grid's uncertainty directions, the least aggressive gamma
  that meets the same margin on the same grid.

Per controller: closed-loop max Re lambda per mu level and over the grid, the number of
unstable points, and the linear effort: RMS pressure command (bar, norm over the four
corners) over 2 s from the 0.1 mm asym2 nudge of the design point (max and mean over the
stable points). Run: ``python -m experiments.envelope.robust_frame [--quick]``; writes
``experiments/envelope/results/robust_frame.{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from controllers.catalogue import default_params, design_controller
from controllers.envelope_designs import ROBUST_E_Z_MM, ROBUST_MARGIN, ROBUST_SPEEDS_KMH
from controllers.hinf import design_hinf
from controllers.robust import design_multimodel, envelope_abscissa, envelope_plants
from controllers.scheduling import design_scheduled
from plant.atomic_io import atomic_write_text
from plant.frame.linear_modes import mode_nudge

OUT = Path(__file__).parent / "results"


def _effort(K_of, grid, ctl, x0, Ts=1e-3, t_end=2.0):
    rms, div = [], []
    steps = round(t_end / Ts)
    for g in grid:
        K = K_of(g)
        Acl = g.Ad - g.Bd[:, list(ctl)] @ K
        x = x0.copy()
        acc = 0.0
        for _ in range(steps):
            u = -K @ x
            acc += float(u @ u)
            x = Acl @ x
        rms.append(np.sqrt(acc / steps) * 1e-5)
        div.append(bool(np.linalg.norm(x) > np.linalg.norm(x0)))
    return np.array(rms), np.array(div)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 speeds x 2 levels x 3 e_z")
    args = ap.parse_args(argv)
    speeds = (5.0, 20.0, 50.0) if args.quick else ROBUST_SPEEDS_KMH
    levels = ("high", "mean") if args.quick else ("high", "mean", "low")
    ez = (0.47, 0.8, 1.0) if args.quick else ROBUST_E_Z_MM
    t0 = time.process_time()
    p = default_params("four-magnet")
    fixed, lp, model = design_controller("lqr-pressure", "four-magnet", p, "frame-brake-ez045")
    grid = envelope_plants(model, p, speeds, levels, ez)
    t_grid = time.process_time() - t0
    ctl = fixed.controlled
    x0 = mode_nudge(model, lp.op, "asym2", 1e-4)
    t1 = time.process_time()
    sched = design_scheduled(model, lp.params, inputs="pressure", mu_level="mean",
                             sample_time=1e-3, meta=lp.meta)
    t_sched = time.process_time() - t1
    t1 = time.process_time()
    robust = design_multimodel(fixed, grid, margin=ROBUST_MARGIN, progress=print)
    t_rob = time.process_time() - t1
    t1 = time.process_time()
    hinf = design_hinf(fixed, lp, grid, margin=ROBUST_MARGIN, progress=print)
    t_hinf = time.process_time() - t1
    gains = {
        "lqr-pressure": lambda g: fixed.K,
        "scheduled-pressure": lambda g: sched.gains_at(g.plant.params.v)[0],
        "robust-pressure": lambda g: robust.K,
        "hinf-pressure": lambda g: hinf.K,
    }
    i_dp = next((i for i, g in enumerate(grid) if g.speed_kmh == 20.0
                 and g.mu_level == "mean" and g.e_z_mm == 0.47), None)
    rows = {}
    for name, K_of in gains.items():
        re = np.array([envelope_abscissa(K_of(g), [g], ctl, 1e-3)[0] for g in grid])
        eff, div = _effort(K_of, grid, ctl, x0)
        per = {lvl: float(max(r for r, g in zip(re, grid) if g.mu_level == lvl))
               for lvl in levels}
        rows[name] = {
            "max_re": float(re.max()), "unstable_points": int(np.sum(re > 0)),
            "n_points": len(grid), "max_re_per_level": per,
            "unstable_at": [g.label for r, g in zip(re, grid) if r > 0],
            "effort_max_bar": float(eff[~div].max()) if np.any(~div) else float("nan"),
            "effort_mean_bar": float(eff[~div].mean()) if np.any(~div) else float("nan"),
            "effort_design_point_bar": float(eff[i_dp]) if i_dp is not None
            else float("nan"),
            "diverging_responses": int(div.sum()),
        }
    out = {"grid": {"speeds_kmh": list(speeds), "mu_levels": list(levels),
                    "e_z_mm": list(ez)},
           "cpu_s": {"grid": t_grid, "scheduled": t_sched, "robust": t_rob, "hinf": t_hinf},
           "robust_design": {k: robust.design_info[k] for k in
                             ("max_re_grid", "max_re_nominal_grid", "rounds",
                              "gain_change_rms_bryson", "met")},
           "hinf_design": {k: hinf.design_info[k] for k in
                           ("gamma", "gamma_opt", "uncertainty_rank", "max_re_grid",
                            "max_re_nominal_grid", "gain_change_rms_bryson", "met")},
           "controllers": rows}
    OUT.mkdir(exist_ok=True)
    stem = "robust_frame_quick" if args.quick else "robust_frame"
    atomic_write_text(OUT / f"{stem}.json", json.dumps(out, indent=2) + "\n")
    md = ["| controller | max Re high | max Re mean | max Re low | unstable points | "
          "effort max bar | effort at design point bar |", "|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        pl = r["max_re_per_level"]
        md.append(f"| {name} | " + " | ".join(f"{pl.get(lv, float('nan')):+.2f}"
                                              for lv in ("high", "mean", "low"))
                  + f" | {r['unstable_points']}/{r['n_points']} | {r['effort_max_bar']:.3f} "
                  f"| {r['effort_design_point_bar']:.3f} |")
    atomic_write_text(OUT / f"{stem}.md", "\n".join(md) + "\n")
    print("\n".join(md))
    print(json.dumps(out["cpu_s"]), json.dumps(out["robust_design"]),
          json.dumps(out["hinf_design"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
