"""Report section "active vs passive" for ``mtbctl demo`` (docs/model_notes.md, "Active
control": metric set and braking-force contract).

Runs the evaluation harness (controllers/evaluation.py) on the single model: the
uncontrolled Table 4.1 limit cycle, the passive Designs 1 and 2, the virtual damper,
voltage and pressure LQR, LQG with current + stop force only and the scheduled
controller, on the ``nominal`` scenario (and the mean-mu braking run at full
resolution; below resolution 0.5 only none, voltage and pressure LQR);
writes a Markdown table, a CSV and a bar chart of F_B vibration RMS and F_B,eq relative
to the steady value. The full study over both models and every scenario is
``experiments/control/compare.py``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from mtbctl.report.registry import Comparison, ReportContext, SectionResult, register_section
from plant.atomic_io import atomic_savefig

__all__ = ["REPORT_CONTROLLERS", "active_vs_passive", "bar_chart", "markdown_table",
           "stopping_chart", "time_histories"]

REPORT_CONTROLLERS = ("none", "design-d1", "design-d2", "virtual-damper", "lqr-voltage",
                      "lqr-pressure", "lqg-voltage", "scheduled-both")
"""Controllers and passive designs of the demo section."""


def bar_chart(rows: list[dict], path: Path, scenario: str, title: str | None = None) -> Path:
    """Bar chart of F_B vibration RMS and F_B,eq per controller for ``scenario``.

    The RMS axis is logarithmic down to a tenth of the smallest non-negligible value
    (rows below that, e.g. a fully damped run, are marked at the axis floor with their
    value), so one quiet row does not stretch the axis over many decades.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("status") == "ok" and r["scenario"] == scenario]
    models = sorted({r["model"] for r in ok})
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / max(1, len(models))
    ctrls = list(dict.fromkeys(r["controller"] for r in ok))
    x = np.arange(len(ctrls))
    all_vib = np.array([r["F_B_vib_rms"] for r in ok], dtype=float)
    top = np.nanmax(all_vib) if all_vib.size and np.any(np.isfinite(all_vib)) else 1.0
    floor = max(top * 1e-4, 1e-3)
    meaningful = all_vib[all_vib > floor]
    floor = meaningful.min() / 10 if meaningful.size else floor
    for k, m in enumerate(models):
        by = {r["controller"]: r for r in ok if r["model"] == m}
        vib = np.array([by[c]["F_B_vib_rms"] if c in by else np.nan for c in ctrls])
        eq = [by[c]["F_B_eq"] / by[c]["F_B_steady"] if c in by else np.nan for c in ctrls]
        axes[0].bar(x + k * width, np.maximum(vib, floor), width, label=m, bottom=0)
        for j, vv in enumerate(vib):
            if np.isfinite(vv) and vv < floor * 1.0001:
                axes[0].annotate(f"{vv:.2g}", (x[j] + k * width, floor), ha="center",
                                 va="bottom", fontsize=6)
        axes[1].bar(x + k * width, eq, width, label=m)
    axes[0].set_yscale("log")
    axes[0].set_ylim(floor, top * 3)
    axes[0].set_ylabel("F_B vibration RMS (N)")
    axes[1].set_ylabel("F_B,eq / steady F_B (-)")
    axes[1].axhline(1.0, color="k", lw=0.8)
    for ax in axes:
        ax.set_xticks(x + 0.4 - width / 2)
        ax.set_xticklabels(ctrls, rotation=60, ha="right", fontsize=7)
        ax.legend(fontsize=7)
    fig.suptitle(title or f"active vs passive, scenario {scenario}")
    atomic_savefig(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def time_histories(runs, path: Path) -> Path:
    """Closed-loop time histories of u, p and F_B, active against passive (one scenario)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for r in runs:
        res = r.sim
        axes[0].plot(res.t, res["F_B"], lw=0.7, label=r.controller)
        u = [n for n in res.input_names if n in ("u_cmd", "u_src")]
        if u:
            axes[1].plot(res.t, res.u[:, res.input_names.index(u[0])], lw=0.7)
        p_col = next((c for c in ("p_cyl", "p_cmd") if c in res.columns), None)
        if p_col is not None:
            axes[2].plot(res.t, np.asarray(res[p_col]) / 1e5, lw=0.7)
    axes[0].set_ylabel("brake force F_B (N)")
    axes[1].set_ylabel("voltage command (V)")
    axes[2].set_ylabel("cylinder pressure (bar)")
    axes[2].set_xlabel("t (s)")
    axes[0].set_title(f"closed loop vs passive, scenario {runs[0].scenario} (single magnet)",
                      fontsize=10)
    axes[0].legend(fontsize=7, ncol=len(runs))
    for ax in axes:
        ax.grid(alpha=0.3)
    atomic_savefig(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def stopping_chart(rows: list[dict], path: Path, scenario: str) -> Path:
    """Stopping distance per controller (from the equivalent brake force (1.19))."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["scenario"] == scenario and r.get("status") == "ok"
          and np.isfinite(r.get("stopping_distance_m", np.nan))]
    fig, ax = plt.subplots(figsize=(8, 3.6))
    names = [r["controller"] for r in ok]
    d = [r["stopping_distance_m"] for r in ok]
    ax.bar(range(len(d)), d, color=["0.5" if n == "none" else "tab:blue" for n in names])
    for k, v in enumerate(d):
        ax.annotate(f"{v:.0f}", (k, v), ha="center", va="bottom", fontsize=7)
    if d:
        ax.set_ylim(0.9 * min(d), 1.05 * max(d))
    ax.set_xticks(range(len(d)))
    ax.set_xticklabels(names, rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("stopping distance (m)")
    ax.set_title(f"stopping distance from F_B,eq (1.19), scenario {scenario}", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    atomic_savefig(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def markdown_table(rows: list[dict]) -> str:
    """The evaluation table as Markdown (N, s, V, bar, 1/s; F_eq/steady = F_B,eq over the
    F_B,eq of the vibration-free steady states)."""
    cols = ("model", "scenario", "controller", "F_B_vib_rms", "F_B_vib_pp", "F_B_eq",
            "F_eq/steady", "stop_contact_lost_s", "u_min", "u_max", "dp_rms_bar",
            "saturated_s", "closed_loop_max_re")
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        if r.get("status", "ok") != "ok":
            lines.append(f"| {r['model']} | {r['scenario']} | {r['controller']} | "
                         + f"{r['status']} |" + " |" * (len(cols) - 4))
            continue
        vals = []
        v: Any
        for c in cols:
            if c == "F_eq/steady":
                v = float(r["F_B_eq"]) / float(r["F_B_steady"])
            else:
                v = r.get(c)
            if isinstance(v, str):
                vals.append(v)
            elif v is None or np.isnan(v):
                vals.append("")
            else:
                vals.append(f"{v:.4g}")
        lines.append("| " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


@register_section("control", "Active vs passive damping", 80)
def active_vs_passive(ctx: ReportContext) -> SectionResult:
    """Evaluate :data:`REPORT_CONTROLLERS` on the single model (see module docstring)."""
    from controllers.evaluation import evaluate, metrics_table

    scenarios = ["nominal"] if ctx.resolution < 1.0 else ["nominal", "brake-mean"]
    ctrls = REPORT_CONTROLLERS if ctx.resolution >= 0.5 else (
        "none", "lqr-voltage", "lqr-pressure")
    rows, runs = [], {}
    for sc in scenarios:
        for c in ctrls:
            r = evaluate(c, sc, "single", ctx.params)
            row = metrics_table([r])[0]
            row["status"] = "ok"
            rows.append(row)
            runs[(c, sc)] = r
    figs = [bar_chart(rows, ctx.out / f"control_bars_{sc}.png", sc) for sc in scenarios]
    shown = [c for c in ("none", "design-d2", "lqr-voltage", "lqr-pressure") if c in ctrls]
    figs.append(time_histories([runs[(c, "nominal")] for c in shown],
                               ctx.out / "control_time_histories.png"))
    if "brake-mean" in scenarios:
        figs.append(stopping_chart(rows, ctx.out / "control_stopping.png", "brake-mean"))
    csv = ctx.out / "control_table.csv"
    cols = [k for k in rows[0] if k != "status"]
    from mtbctl.report.registry import write_csv

    write_csv(csv, cols, [[r[c] for r in rows] for c in cols])
    nom = {r["controller"]: r for r in rows if r["scenario"] == "nominal"}
    base, lqr = nom["none"], nom["lqr-voltage"]
    md = ("Nonlinear closed loops on the single model (controllers/evaluation.py; 1 ms "
          "zero-order hold, seeded sensor noise). `none` is the uncontrolled limit cycle "
          f"of Table 4.1; the steady brake force is {base['F_B_steady']:.0f} N.\n\n"
          + markdown_table(rows))
    src = "docs/model_notes.md (active control)"
    comps = [
        Comparison("F_B,eq on the limit cycle / steady F_B",
                   f"{base['F_B_eq'] / base['F_B_steady']:.3f}",
                   "≈ 0.75 (\"about a quarter below\")", src,
                   "as expected" if abs(base["F_B_eq"] / base["F_B_steady"] - 0.75) < 0.08
                   else "differs", kind="control"),
        Comparison("voltage LQR (Bryson): command range (V)",
                   f"{lqr['u_min']:.0f} ... {lqr['u_max']:.0f}", "≈ 55 ... 120", src,
                   "wider than expected, inside [0, 180] V" if lqr["u_min"] < 55
                   or lqr["u_max"] > 120 else "as expected", kind="control"),
        Comparison("voltage LQR: F_B,eq / steady F_B", f"{lqr['F_B_eq'] / lqr['F_B_steady']:.4f}",
                   "within 5 % of 1", src,
                   "target met" if abs(lqr["F_B_eq"] / lqr["F_B_steady"] - 1) < 0.05
                   else "target not met", kind="control"),
    ]
    return SectionResult("Active vs passive damping", md, figs, [csv], comps)



