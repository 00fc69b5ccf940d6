"""Constrained MPC vs pressure LQR on a developed asym2 vibration of the flexible frame.

The setting of docs/control.md ("What the valve needs"): four-magnet frame at 20 km/h,
mean mu, e_z = 0.47 mm, default valve (T_p = 30 ms, 50 bar/s, 0-10 bar), started from the
braking steady state plus an asym2 nudge of ``--nudge-mm`` (default 1 mm at A1), 1.5 s,
nonlinear closed loop (plant/simulate.py, controller every 1 ms). Controllers: the
discrete pressure LQR (1 ms) and :func:`controllers.mpc.design_mpc` (1 ms, horizon
60 samples, moves held 5 samples). Reported: A1 lateral amplitude in the first and last
0.3 s, share of samples with a command outside 0-10 bar and with the valve in its rate
clip (|p_cmd - p_cyl| > T_p dp_max), and the MPC's solve times (CPU) against the 1 ms
period. Run: ``python -m experiments.envelope.mpc_frame [--nudge-mm 1] [--t-end 1.5]
[--t-p-ms 30] [--dp-max-bar-s 50] [--p-max-bar 10] [--horizon 60] [--block 5]``; writes
``experiments/envelope/results/mpc_frame_<nudge>mm[_valve...].{json,md}``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from controllers.linear_plant import linear_plant
from controllers.lqr import design_lqr
from controllers.mpc import design_mpc
from plant.actuation import actuated_model
from plant.actuator_bases import individual_base
from plant.actuators import PneumaticCylinder
from plant.atomic_io import atomic_write_text
from plant.frame.linear_modes import mode_nudge
from plant.presets import preset
from plant.simulate import Simulator
from plant.units import BAR, kmh_to_ms

OUT = Path(__file__).parent / "results"


def run(nudge_mm: float = 1.0, t_end: float = 1.5, horizon: int = 60, block: int = 5,
        cylinder: PneumaticCylinder | None = None, tolerance: float = 1e-5,
        time_limit: float | None = None):
    """Both controllers from the same nudge; returns the result rows.

    ``cylinder`` sets the valve (lag ``T_p``, rate ``dp_max``, range ``p_max``); default
    :class:`plant.actuators.PneumaticCylinder` (30 ms, 50 bar/s, 0-10 bar).
    """
    P20 = preset("thesis-ch5-frame").replace(v=kmh_to_ms(20))
    cyl = PneumaticCylinder() if cylinder is None else cylinder
    model = actuated_model(individual_base("four-magnet", P20), "both-individual",
                           cylinder=cyl)
    lp = linear_plant(model, P20)
    band = cyl.T_p * cyl.dp_max
    ip = [model.input_names.index(f"p_cmd_{m}") for m in "ABCD"]
    ic = [model.state_names.index(f"p_cyl_{m}") for m in "ABCD"]
    rows = {}
    for name in ("lqr-pressure", "mpc-pressure"):
        t0 = time.process_time()
        if name == "lqr-pressure":
            c = design_lqr(lp, "pressure", sample_time=1e-3, margins=False)
        else:
            c = design_mpc(lp, sample_time=1e-3, horizon=horizon, block=block,
                           tolerance=tolerance, time_limit=time_limit)
        t_design = time.process_time() - t0
        x0 = lp.op.x + mode_nudge(model, lp.op, "asym2", nudge_mm * 1e-3)
        sim = Simulator(model, P20, inputs=dict(zip(model.input_names, lp.op.u, strict=True)),
                        rtol=1e-6, atol=1e-9)
        t0 = time.process_time()
        res = sim.run(t_end, x0, dt_out=1e-3, controller=c)
        t_sim = time.process_time() - t0
        y = res["y_A1"] - lp.op.outputs["y_A1"]
        n = 300
        P, C = res.u[:, ip], res.x[:, ic]
        r = {"A1_amp_start_mm": 0.5 * float(np.ptp(y[:n])) * 1e3,
             "A1_amp_end_mm": 0.5 * float(np.ptp(y[-n:])) * 1e3,
             "cmd_out_of_range_share": float(np.mean(np.any((P < -1e-6)
                                                            | (P > cyl.p_max + 1e-6), axis=1))),
             "rate_clip_share": float(np.mean(np.any(np.abs(P - C) > band * 1.001, axis=1))),
             "p_cmd_min_bar": float(P.min() / BAR), "p_cmd_max_bar": float(P.max() / BAR),
             "design_cpu_s": t_design, "sim_cpu_s": t_sim}
        if name == "mpc-pressure":
            r["timing"] = c.timing()
            r["qp_status"] = dict(c.status_counts)
            r["qp"] = {k: c.design_info[k] for k in ("horizon", "block", "qp_variables",
                                                     "qp_constraints")}
        rows[name] = r
        print(name, json.dumps(r), flush=True)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nudge-mm", type=float, default=1.0)
    ap.add_argument("--t-end", type=float, default=1.5)
    ap.add_argument("--t-p-ms", type=float, default=30.0, help="valve lag T_p (ms)")
    ap.add_argument("--dp-max-bar-s", type=float, default=50.0, help="valve rate (bar/s)")
    ap.add_argument("--p-max-bar", type=float, default=10.0, help="pressure range (bar)")
    ap.add_argument("--horizon", type=int, default=60, help="MPC horizon (samples)")
    ap.add_argument("--block", type=int, default=5, help="samples a move is held")
    ap.add_argument("--tolerance", type=float, default=1e-5, help="OSQP tolerance")
    ap.add_argument("--time-limit-ms", type=float, default=None,
                    help="OSQP time limit per solve (ms)")
    args = ap.parse_args(argv)
    cyl = PneumaticCylinder(T_p=args.t_p_ms * 1e-3, dp_max=args.dp_max_bar_s * BAR,
                            p_max=args.p_max_bar * BAR)
    rows = run(args.nudge_mm, args.t_end, args.horizon, args.block, cylinder=cyl,
               tolerance=args.tolerance,
               time_limit=None if args.time_limit_ms is None else args.time_limit_ms * 1e-3)
    load = os.getloadavg()[0]
    valve = {"T_p_ms": args.t_p_ms, "dp_max_bar_s": args.dp_max_bar_s,
             "p_max_bar": args.p_max_bar, "horizon": args.horizon, "block": args.block,
             "tolerance": args.tolerance, "time_limit_ms": args.time_limit_ms}
    out = {"nudge_mm": args.nudge_mm, "t_end": args.t_end, "load_1min": load,
           "valve": valve, "controllers": rows}
    OUT.mkdir(exist_ok=True)
    default = PneumaticCylinder()
    tag = "" if (cyl.T_p, cyl.dp_max, cyl.p_max) == (default.T_p, default.dp_max,
                                                       default.p_max) else (
        f"_valve{args.t_p_ms:g}ms_{args.dp_max_bar_s:g}bps_{args.p_max_bar:g}bar")
    if (args.horizon, args.block) != (60, 5):
        tag += f"_N{args.horizon}b{args.block}"
    if args.tolerance != 1e-5:
        tag += f"_tol{args.tolerance:g}"
    if args.time_limit_ms is not None:
        tag += f"_tl{args.time_limit_ms:g}ms"
    stem = f"mpc_frame_{args.nudge_mm:g}mm{tag}"
    atomic_write_text(OUT / f"{stem}.json", json.dumps(out, indent=2) + "\n")
    md = ["| controller | A1 first 0.3 s mm | A1 last 0.3 s mm | command out of range | "
          "valve in rate clip |", "|---|---|---|---|---|"]
    for k, r in rows.items():
        md.append(f"| {k} | {r['A1_amp_start_mm']:.3g} | {r['A1_amp_end_mm']:.3g} | "
                  f"{r['cmd_out_of_range_share']:.0%} | {r['rate_clip_share']:.0%} |")
    t = rows["mpc-pressure"]["timing"]
    md.append("")
    md.append(f"MPC solve time (CPU, {t['n']} solves, load {load:.1f}): median "
              f"{t['median_s'] * 1e3:.3f} ms, p99 {t['p99_s'] * 1e3:.3f} ms, max "
              f"{t['max_s'] * 1e3:.3f} ms against the 1 ms period.")
    atomic_write_text(OUT / f"{stem}.md", "\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
