"""Report section "active vs passive" for ``mtbctl demo`` (DESIGN.md §7).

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

import numpy as np

from mtbctl.report.registry import Comparison, ReportContext, SectionResult, register_section
from plant.atomic_io import atomic_savefig

__all__ = ["REPORT_CONTROLLERS", "active_vs_passive", "bar_chart", "markdown_table"]

REPORT_CONTROLLERS = ("none", "design-d1", "design-d2", "virtual-damper", "lqr-voltage",
                      "lqr-pressure", "lqg-voltage", "scheduled-both")
"""Controllers and passive designs of the demo section."""


def bar_chart(rows: list[dict], path: Path, scenario: str) -> Path:
    """Bar chart of F_B vibration RMS and F_B,eq per controller for ``scenario``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r.get("status") == "ok" and r["scenario"] == scenario]
    models = sorted({r["model"] for r in ok})
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / max(1, len(models))
    ctrls = list(dict.fromkeys(r["controller"] for r in ok))
    x = np.arange(len(ctrls))
    for k, m in enumerate(models):
        by = {r["controller"]: r for r in ok if r["model"] == m}
        vib = [by[c]["F_B_vib_rms"] if c in by else np.nan for c in ctrls]
        eq = [by[c]["F_B_eq"] / by[c]["F_B_steady"] if c in by else np.nan for c in ctrls]
        axes[0].bar(x + k * width, vib, width, label=m)
        axes[1].bar(x + k * width, eq, width, label=m)
    axes[0].set_yscale("log")
    axes[0].set_ylabel("F_B vibration RMS (N)")
    axes[1].set_ylabel("F_B,eq / steady F_B (-)")
    axes[1].axhline(1.0, color="k", lw=0.8)
    for ax in axes:
        ax.set_xticks(x + 0.4 - width / 2)
        ax.set_xticklabels(ctrls, rotation=60, ha="right", fontsize=7)
        ax.legend(fontsize=7)
    fig.suptitle(f"active vs passive, scenario {scenario}")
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


@register_section("control", "Active vs passive damping (DESIGN.md §7)", 80)
def active_vs_passive(ctx: ReportContext) -> SectionResult:
    """Evaluate :data:`REPORT_CONTROLLERS` on the single model (see module docstring)."""
    from controllers.evaluation import evaluate, metrics_table

    scenarios = ["nominal"] if ctx.resolution < 1.0 else ["nominal", "brake-mean"]
    ctrls = REPORT_CONTROLLERS if ctx.resolution >= 0.5 else (
        "none", "lqr-voltage", "lqr-pressure")
    rows = []
    for sc in scenarios:
        for c in ctrls:
            r = evaluate(c, sc, "single", ctx.params)
            row = metrics_table([r])[0]
            row["status"] = "ok"
            rows.append(row)
    figs = [bar_chart(rows, ctx.out / f"control_bars_{sc}.png", sc) for sc in scenarios]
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
    comps = [
        Comparison("F_B,eq on the limit cycle / steady F_B",
                   f"{base['F_B_eq'] / base['F_B_steady']:.3f}",
                   "≈ 0.75 (\"a quarter below\", DESIGN.md §7)", "DESIGN.md §7",
                   "reproduced" if abs(base["F_B_eq"] / base["F_B_steady"] - 0.75) < 0.08
                   else "NOT reproduced"),
        Comparison("voltage LQR (Bryson): command range (V)",
                   f"{lqr['u_min']:.0f} ... {lqr['u_max']:.0f}", "≈ 55 ... 120",
                   "DESIGN.md §7",
                   "wider than stated, inside [0, 180] V" if lqr["u_min"] < 55
                   or lqr["u_max"] > 120 else "reproduced"),
        Comparison("voltage LQR: F_B,eq / steady F_B", f"{lqr['F_B_eq'] / lqr['F_B_steady']:.4f}",
                   "within 5 % of 1", "issue 5",
                   "reproduced" if abs(lqr["F_B_eq"] / lqr["F_B_steady"] - 1) < 0.05
                   else "NOT reproduced"),
    ]
    return SectionResult("Active vs passive damping", md, figs, [csv], comps)



