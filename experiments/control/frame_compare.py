"""Active damping on the four-magnet flexible frame (plant/frame/model.py).

Parts (``--parts``, default all, in this order):

- ``pbh``: PBH modal input gains (controllers/modal.py) of asym2, sym1, asym1 at 20 km/h,
  mean mu, e_z = 0.47 mm for common voltage, common pressure and individual pressures,
  original and Design 3;
- ``design``: discrete LQR (1 ms, Bryson frame rule) on the individual pressures, on
  voltage + individual pressures, LQG on the individual pressures with the frame sensors
  (loop currents, stop forces, bending proxies, magnet accelerations) and voltage LQR on
  Design 3: closed-loop eigenvalues at the design point and max Re over 5-70 km/h;
- ``valve``: what the valve would need: (a) linear: for T_p = 30 … 1 ms the LQR's
  closed-loop response to the 0.1 mm asym2 nudge and the peak pressure rate and
  deviation it demands; (b) nonlinear: constant 20 km/h, 1.5 s from the nudge, LQR on the
  individual pressures with T_p x dp_max on a grid, A1 amplitude growth;
- ``eval``: every controller and passive design on ``frame-brake-ez045`` and
  ``frame-brake-ez080`` (controllers/evaluation.py), with the uncontrolled baseline;
- ``plots``: F_B,A time histories of :data:`PLOT_CONTROLLERS` against the uncontrolled
  run (re-simulated, no table rows);
- ``robust``: closed-loop max Re of the fixed designs over e_z = 0-1 mm x 5-70 km/h x
  high/mean/low mu (controllers.robustness.robustness_ez).

Run: ``OMP_NUM_THREADS=1 python -m experiments.control.frame_compare [--out DIR]
[--parts pbh,design,valve,eval,robust] [--quick]``. Writes ``frame_results.json``,
``frame_table.md`` and PNGs into DIR (default experiments/control/results/frame).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from controllers.catalogue import split_combination
from controllers.errors import DesignError
from controllers.evaluation import evaluate, metrics_table
from controllers.linear_plant import linear_plant
from controllers.lqr import design_lqr, discretize
from controllers.modal import modal_controllability
from controllers.observer import design_lqg
from controllers.robustness import robustness_ez
from plant.actuation import actuated_model
from plant.actuator_bases import individual_base
from plant.actuators import PneumaticCylinder
from plant.atomic_io import atomic_savefig, atomic_write_text, to_jsonable
from plant.frame.linear_modes import mode_nudge
from plant.presets import preset
from plant.simulate import Simulator
from plant.units import BAR, kmh_to_ms

P0 = preset("thesis-ch5-frame")
P20 = P0.replace(v=kmh_to_ms(20))
PRESSURES = ("p_cmd_A", "p_cmd_B", "p_cmd_C", "p_cmd_D")
EVAL_CONTROLLERS = ("none", "design-d1", "design-d2", "design-d3", "lqr-voltage",
                    "lqr-pressure", "lqr-pressure-hp", "lqr-both-hp", "lqg-pressure",
                    "lqg-pressure-hp", "scheduled-pressure", "design-d3+lqr-voltage",
                    "design-d3+lqr-voltage-hp")
EVAL_SCENARIOS = ("frame-brake-ez045", "frame-brake-ez080")
PLOT_CONTROLLERS = ("lqr-pressure", "lqr-pressure-hp", "design-d3", "design-d3+lqr-voltage-hp")
"""Controllers whose F_B,A time history is plotted against the uncontrolled run."""
COLUMNS = ("scenario", "controller", "F_B_vib_rms", "F_B_vib_pp", "F_B_eq",
           "stop_contact_lost_s", "stopping_distance_m", "u_min", "u_max", "dp_rms_bar",
           "saturated_s", "closed_loop_max_re", "baseline_F_B_vib_rms", "baseline_F_B_eq",
           "F_B_steady", "status")


def part_pbh() -> dict:
    """PBH gains per design, input set and mode."""
    out = {}
    for design in ("original", "d3"):
        lp_c = linear_plant("four-magnet", P20, actuation="both", design=design)
        lp_i = linear_plant("four-magnet", P20, actuation="both-individual", design=design)
        sets = {"common voltage": (lp_c, ("u_cmd",)), "common pressure": (lp_c, ("p_cmd",)),
                "individual pressures": (lp_i, PRESSURES)}
        out[design] = {k: {lbl: g.as_dict() for lbl, g in
                           modal_controllability(lp, ins).items()}
                       for k, (lp, ins) in sets.items()}
    return out


def _cl_summary(ctrl, lp, model, params) -> dict:
    from controllers.closed_loop import closed_loop_max_re

    E = np.asarray(ctrl.design_info["closed_loop_eigenvalues"])
    near = E[np.argmin(np.abs(E.imag - 2 * np.pi * 27.7))]
    sr = closed_loop_max_re(ctrl, model, params)
    return {"max_re_design_point": float(E.real.max()),
            "eig_near_27Hz": [float(near.real), float(near.imag / (2 * np.pi))],
            "top_eigenvalues": [[float(e.real), float(e.imag / (2 * np.pi))] for e in E[:6]],
            "speed_range": sr}


def return_difference(c, lp, n_w: int = 600) -> dict:
    """Multivariable robustness of a discrete state feedback: min over frequency of
    sigma_min(I + L(e^{jwT})), L = K (zI - Ad)^-1 Bd broken at all controlled inputs,
    and the disk margins it guarantees (gain [1/(1+s), 1/(1-s)], phase +-2 asin(s/2));
    inputs scaled by their Bryson ranges."""
    A = np.asarray(lp.sys.A)
    Ad, Bd = discretize(A, np.asarray(lp.sys.B)[:, list(c.controlled)], c.sample_time)
    n, m = A.shape[0], Bd.shape[1]
    # inputs scaled by their Bryson ranges (sigma(I + L) is not scale invariant)
    sc = np.array([c.design_info["input_scale"][c.input_names[i]] for i in c.controlled])
    s_min = np.inf
    for w in np.linspace(0.5, np.pi / c.sample_time, n_w):
        z = np.exp(1j * w * c.sample_time)
        L = (c.K @ np.linalg.solve(z * np.eye(n) - Ad, Bd * sc[None, :])) / sc[:, None]
        s_min = min(s_min, float(np.linalg.svd(np.eye(m) + L, compute_uv=False).min()))
    s = min(s_min, 0.999999)
    return {"min_sv_I_plus_L": s_min, "gain_margin_db": [float(20 * np.log10(1 / (1 + s))),
                                                        float(20 * np.log10(1 / (1 - s)))],
            "phase_margin_deg": float(np.degrees(2 * np.arcsin(s / 2)))}


def part_design() -> dict:
    """Designs at 20 km/h, mean mu, e_z = 0.47 mm."""
    out = {}
    lp = linear_plant("four-magnet", P20, actuation="both-individual")
    ol = np.linalg.eigvals(np.asarray(lp.sys.A))
    out["open_loop_max_re"] = float(ol.real.max())
    for name, make in (
        ("lqr-pressure", lambda: design_lqr(lp, "pressure", sample_time=1e-3, margins=False)),
        ("lqr-both", lambda: design_lqr(lp, "both", sample_time=1e-3, margins=False)),
        ("lqg-pressure", lambda: design_lqg(lp, "pressure", sample_time=1e-3)),
    ):
        c = make()
        out[name] = _cl_summary(c, lp, lp.model, P0)
        out[name]["K_max"] = float(np.abs(c.K).max())
        if name.startswith("lqr"):
            out[name]["robustness"] = return_difference(c, lp)
    try:
        design_lqr(lp, "voltage", sample_time=1e-3, margins=False)
    except DesignError as exc:
        out["lqr-voltage"] = {"error": str(exc)}
    lp3 = linear_plant("four-magnet", P20, actuation="both-individual", design="d3")
    out["d3_open_loop_max_re"] = float(np.linalg.eigvals(np.asarray(lp3.sys.A)).real.max())
    c3 = design_lqr(lp3, "voltage", sample_time=1e-3, margins=False)
    out["design-d3+lqr-voltage"] = _cl_summary(c3, lp3, lp3.model, P0)
    out["design-d3+lqr-voltage"]["robustness"] = return_difference(c3, lp3)
    from controllers.baselines import design_none
    from controllers.closed_loop import closed_loop_max_re

    out["design-d3 (passive)"] = {"speed_range": closed_loop_max_re(
        design_none(lp3, 1e-3), lp3.model, P0)}
    out["original (passive)"] = {"speed_range": closed_loop_max_re(
        design_none(lp, 1e-3), lp.model, P0)}
    return out


def _plant_with(cyl: PneumaticCylinder):
    base = individual_base("four-magnet", P20)
    model = actuated_model(base, "both-individual", cylinder=cyl)
    return model, linear_plant(model, P20)


def part_valve(quick: bool = False, amplitudes=(1e-4,), linear: bool = True,
               grid_T=(0.03, 0.01, 0.003), grid_r=(50.0, 200.0, 1000.0, 5000.0)) -> dict:
    """Required valve bandwidth / rate for the pressure LQR on asym2 (nudge amplitudes
    at A1 in m)."""
    out: dict = {"linear": [], "nonlinear": []}
    for T_p in (0.03, 0.01, 0.003, 0.001) if linear else ():
        model, lp = _plant_with(PneumaticCylinder(T_p=T_p))
        c = design_lqr(lp, "pressure", sample_time=1e-3, margins=False)
        A, B = np.asarray(lp.sys.A), np.asarray(lp.sys.B)[:, list(c.controlled)]
        Ad, Bd = discretize(A, B, 1e-3)
        x = mode_nudge(model, lp.op, "asym2", 1e-4)
        ip = [lp.state_names.index(n.replace("cmd", "cyl")) for n in PRESSURES]
        rate, dp_cmd, dp_cyl = 0.0, 0.0, 0.0
        for _ in range(1000):
            du = -c.K @ x
            rate = max(rate, float(np.abs((du - x[ip]) / T_p).max()))
            dp_cmd = max(dp_cmd, float(np.abs(du).max()))
            dp_cyl = max(dp_cyl, float(np.abs(x[ip]).max()))
            x = Ad @ x + Bd @ du
        E = c.design_info["closed_loop_eigenvalues"]
        out["linear"].append({"T_p_ms": T_p * 1e3, "max_re": float(E.real.max()),
                              "peak_rate_bar_s": rate / BAR, "peak_dp_cmd_bar": dp_cmd / BAR,
                              "peak_dp_cyl_bar": dp_cyl / BAR})
        print(f"valve linear T_p={T_p * 1e3:g} ms: max Re {E.real.max():.3f}, peak rate "
              f"{rate / BAR:.0f} bar/s, peak dp_cmd {dp_cmd / BAR:.2f} bar", flush=True)
    grid_T = grid_T if not quick else (0.03,)
    grid_r = grid_r if not quick else (50.0,)
    t_end = 1.5 if not quick else 0.3
    for amp, T_p, r in [(a, T, r) for a in amplitudes for T in grid_T for r in grid_r]:
        t0 = time.time()
        model, lp = _plant_with(PneumaticCylinder(T_p=T_p, dp_max=r * BAR))
        c = design_lqr(lp, "pressure", sample_time=1e-3, margins=False)
        x0 = lp.op.x + mode_nudge(model, lp.op, "asym2", amp)
        sim = Simulator(model, P20, inputs=dict(zip(model.input_names, lp.op.u, strict=True)),
                        rtol=1e-6, atol=1e-9)
        res = sim.run(t_end, x0, dt_out=1e-3, controller=c)
        y = res["y_A1"] - lp.op.outputs["y_A1"]
        n = max(int(0.3 / 1e-3), 10)
        a0, a1 = 0.5 * np.ptp(y[:n]), 0.5 * np.ptp(y[-n:])
        P = res.u[:, 1:5]
        sat = float(np.mean(np.any((P < 0) | (P > PneumaticCylinder().p_max), axis=1)))
        out["nonlinear"].append({
            "nudge_mm": amp * 1e3, "T_p_ms": T_p * 1e3, "dp_max_bar_s": r,
            "A1_amp_start_mm": a0 * 1e3, "A1_amp_end_mm": a1 * 1e3,
            "growth": a1 / a0 if a0 > 0 else float("nan"), "cmd_saturated_share": sat,
            "wall_s": time.time() - t0})
        print(f"valve nonlinear nudge {amp * 1e3:g} mm, T_p = {T_p * 1e3:g} ms, dp_max = "
              f"{r:g} bar/s: A1 {a0 * 1e3:.3f} -> {a1 * 1e3:.3f} mm, command saturated "
              f"{sat:.0%}", flush=True)
    return out


def part_eval(scenarios, controllers) -> tuple[list[dict], list]:
    """Nonlinear runs: rows of the table and the EvalRun objects."""
    rows, runs = [], []
    for s in scenarios:
        for c in controllers:
            t0 = time.time()
            try:
                r = evaluate(c, s, "four-magnet")
            except DesignError as exc:
                rows.append({"scenario": s, "controller": c,
                             "status": f"not designable: {str(exc).split(':')[0]}"})
                print(s, c, "not designable", flush=True)
                continue
            runs.append(r)
            row = metrics_table([r])[0]
            row["status"] = "ok"
            rows.append(row)
            print(f"{s} {c}: vib {row['F_B_vib_rms']:.0f} N (base "
                  f"{row['baseline_F_B_vib_rms']:.0f}), lost {row['stop_contact_lost_s']:.2f} s,"
                  f" max Re {row['closed_loop_max_re']:.2f} ({time.time() - t0:.0f} s)",
                  flush=True)
    return rows, runs


def part_robust(quick: bool = False) -> dict:
    """Closed-loop max Re over e_z x speed x mu level of fixed designs."""
    from controllers.catalogue import design_controller
    from controllers.scenarios import scenario_by_name

    sc = scenario_by_name("frame-brake-ez045")
    ez = (0.0, 0.47, 1.0) if quick else (0.0, 0.2, 0.4, 0.45, 0.47, 0.5, 0.6, 0.8, 1.0)
    v = (10, 20, 40) if quick else (5, 10, 15, 20, 25, 30, 40, 50, 60, 70)
    out = {}
    for name in ("none", "lqr-pressure", "lqg-pressure", "design-d3+lqr-voltage",
                 "design-d3"):
        passive, active = split_combination(name)
        design = passive[7:] if passive else "original"
        ctrl, _, model = design_controller(active or "none", "four-magnet", P0, sc, 1e-3,
                                            design)
        t0 = time.time()
        out[name] = robustness_ez(ctrl, model, P0, ez, v_kmh=v)
        for lvl, d in out[name].items():
            print(f"robust {name} {lvl}: max Re per e_z {np.round(d['max_re'], 2).tolist()}"
                  f" ({time.time() - t0:.0f} s)", flush=True)
    return out


def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "–"
    return f"{v:.4g}"


def markdown(results: dict) -> str:
    """The frame tables as markdown."""
    lines = []
    if "pbh" in results:
        lines += ["### PBH modal input gains (20 km/h, mean mu, e_z = 0.47 mm)", "",
                  "|w^H b| with w^H v = 1 and v scaled to 1 m lateral amplitude at A1: m/s of "
                  "A1 amplitude per V (voltage) or per bar (pressure); individual: per corner "
                  "(A / B / C / D) and the norm.", "",
                  "| design | inputs | asym2 | sym1 | asym1 |", "|---|---|---|---|---|"]
        for d, sets in results["pbh"].items():
            for k, modes in sets.items():
                cells = []
                for lbl in ("asym2", "sym1", "asym1"):
                    g = modes.get(lbl)
                    if g is None:
                        cells.append("–")
                    elif len(g["gains"]) > 1:
                        cells.append(" / ".join(f"{x:.3g}" for x in g["gains"].values())
                                     + f" (norm {g['total']:.3g})")
                    else:
                        cells.append(f"{g['total']:.3g}")
                lines.append(f"| {d} | {k} | " + " | ".join(cells) + " |")
        lines.append("")
    if "design" in results:
        r = results["design"]
        lines += ["### Designs at 20 km/h, mean mu, e_z = 0.47 mm (1 ms, Bryson frame rule)",
                  "", f"Open loop max Re: original {r['open_loop_max_re']:.3f} 1/s, Design 3 "
                  f"{r['d3_open_loop_max_re']:.3f} 1/s.", "",
                  "| controller | max Re design point | eig near 27.7 Hz (Re, Hz) | max Re "
                  "5-70 km/h | unstable at (km/h) |", "|---|---|---|---|---|"]
        for k, d in r.items():
            if not isinstance(d, dict):
                continue
            if "error" in d:
                lines.append(f"| {k} | not designable: {d['error'][:90]}… | | | |")
                continue
            sr = d["speed_range"]
            near = d.get("eig_near_27Hz")
            lines.append(f"| {k} | {_fmt(d.get('max_re_design_point'))} | "
                         + (f"{near[0]:.3g}, {near[1]:.3g}" if near else "–")
                         + f" | {sr['max_re_overall']:.3g} | {sr['unstable_v_kmh'] or '–'} |")
        lines.append("")
    if "valve" in results:
        lines += ["### Valve requirement (pressure LQR, 0.1 mm asym2 nudge, 20 km/h)", "",
                  "Linear closed loop (no limits):", "",
                  "| T_p ms | max Re 1/s | peak dp/dt bar/s | peak Δp_cmd bar | peak Δp_cyl bar |",
                  "|---|---|---|---|---|"]
        for d in results["valve"]["linear"]:
            lines.append(f"| {d['T_p_ms']:g} | {d['max_re']:.3g} | {d['peak_rate_bar_s']:.4g} | "
                         f"{d['peak_dp_cmd_bar']:.3g} | {d['peak_dp_cyl_bar']:.3g} |")
        lines += ["", "Nonlinear (limits 0-10 bar and the rate limit), A1 lateral amplitude "
                  "over the first / last 0.3 s:", "",
                  "| nudge mm | T_p ms | dp_max bar/s | A1 start mm | A1 end mm | growth | "
                  "command saturated |", "|---|---|---|---|---|---|---|"]
        for d in results["valve"]["nonlinear"]:
            lines.append(f"| {d.get('nudge_mm', 0.1):g} | {d['T_p_ms']:g} | "
                         f"{d['dp_max_bar_s']:g} | "
                         f"{d['A1_amp_start_mm']:.3g} | {d['A1_amp_end_mm']:.3g} | "
                         f"{d['growth']:.3g} | {d['cmd_saturated_share']:.0%} |")
        lines.append("")
    if "eval" in results:
        lines += ["### Nonlinear braking runs (43.2 -> 3 km/h, mean mu)", "",
                  "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
        for row in results["eval"]:
            lines.append("| " + " | ".join(_fmt(row.get(c)) for c in COLUMNS) + " |")
        lines.append("")
    if "robust" in results:
        lines += ["### Robustness over e_z (designs at 0.47 mm, 20 km/h, mean mu)", "",
                  "max Re (1/s) of the closed loop over 5-70 km/h per e_z (mm):", ""]
        for name, lv in results["robust"].items():
            ez = next(iter(lv.values()))["e_z_mm"]
            if name == next(iter(results["robust"])):
                lines += ["| controller | mu | " + " | ".join(f"{e:g}" for e in ez) + " |",
                          "|---|---|" + "---|" * len(ez)]
            for lvl, d in lv.items():
                lines.append(f"| {name} | {lvl} | " + " | ".join(f"{x:.2f}" for x in
                                                                d["max_re"]) + " |")
        lines.append("")
    return "\n".join(lines)


def _plots(results: dict, runs, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if runs:
        for s in sorted({r.scenario for r in runs}):
            fig, ax = plt.subplots(figsize=(9, 4))
            shown = False
            for r in runs:
                if r.scenario != s or r.controller not in PLOT_CONTROLLERS:
                    continue
                if not shown:
                    ax.plot(r.sim_baseline.t, r.sim_baseline["F_B_A"] / 1e3, "k:", lw=0.6,
                            label="none")
                    shown = True
                ax.plot(r.sim.t, r.sim["F_B_A"] / 1e3, lw=0.6, label=r.controller)
            ax.set(xlabel="t (s)", ylabel="F_B,A (kN)", title=s)
            ax.legend(fontsize=8)
            atomic_savefig(fig, out / f"{s}_F_B_A.png")
            plt.close(fig)
    if "robust" in results:
        fig, ax = plt.subplots(figsize=(7, 4))
        for name, lv in results["robust"].items():
            d = lv["mean"]
            ax.plot(d["e_z_mm"], d["max_re"], "o-", label=name)
        ax.axhline(0, color="k", lw=0.5)
        ax.set(xlabel="e_z (mm)", ylabel="closed-loop max Re 5-70 km/h (1/s)",
               title="robustness over e_z (mean mu)")
        ax.legend(fontsize=8)
        atomic_savefig(fig, out / "robust_ez.png")
        plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("experiments/control/results/frame"))
    ap.add_argument("--parts", default="pbh,design,valve,eval,robust")
    ap.add_argument("--controllers", default=",".join(EVAL_CONTROLLERS))
    ap.add_argument("--scenarios", default=",".join(EVAL_SCENARIOS))
    ap.add_argument("--quick", action="store_true", help="smoke run (short grids)")
    ap.add_argument("--valve-T-ms", default="30,3",
                    help="valve time constants (ms) of the valve-large part")
    ap.add_argument("--valve-rates", default="50,200,1000,5000",
                    help="rate limits (bar/s) of the valve-large part")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    path = a.out / "frame_results.json"
    results = json.loads(path.read_text()) if path.exists() else {}
    runs = []
    for part in a.parts.split(","):
        t0 = time.time()
        if part == "pbh":
            results["pbh"] = part_pbh()
        elif part == "design":
            results["design"] = part_design()
        elif part == "valve":
            results["valve"] = part_valve(a.quick)
        elif part == "valve-large":  # add the 1 mm nudge to a finished valve part
            extra = part_valve(a.quick, amplitudes=(1e-3,), linear=False,
                               grid_T=tuple(float(t) * 1e-3 for t in a.valve_T_ms.split(",")),
                               grid_r=tuple(float(r) for r in a.valve_rates.split(",")))
            results.setdefault("valve", {"linear": [], "nonlinear": []})

            def key(d):
                return (d.get("nudge_mm", 0.1), d["T_p_ms"], d["dp_max_bar_s"])
            new = {key(d) for d in extra["nonlinear"]}
            results["valve"]["nonlinear"] = sorted(
                [d for d in results["valve"]["nonlinear"] if key(d) not in new]
                + extra["nonlinear"], key=lambda d: (key(d)[0], -key(d)[1], key(d)[2]))
        elif part == "eval":
            rows, runs = part_eval(a.scenarios.split(","), a.controllers.split(","))
            new = {(r["scenario"], r["controller"]) for r in rows}
            results["eval"] = [r for r in results.get("eval", [])
                               if (r["scenario"], r["controller"]) not in new] + rows
        elif part == "plots":  # time histories only (no table rows)
            runs = [evaluate(c, s, "four-magnet", speed_range=False)
                    for s in a.scenarios.split(",") for c in PLOT_CONTROLLERS]
        elif part == "robust":
            results["robust"] = part_robust(a.quick)
        else:
            print(f"unknown part {part!r}", file=sys.stderr)
            return 2
        print(f"part {part}: {time.time() - t0:.0f} s", flush=True)
        atomic_write_text(path, json.dumps(to_jsonable(results), indent=1) + "\n")
        atomic_write_text(a.out / "frame_table.md", markdown(results) + "\n")
    _plots(results, runs, a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
