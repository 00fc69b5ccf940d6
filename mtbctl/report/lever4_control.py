"""Report section "four-magnet active vs passive" for ``mtbctl demo``, with RL rows.

Runs the evaluation harness (controllers/evaluation.py) on the four-magnet lever model
(``four-magnet-lever``, preset ``thesis-ch5-lever4``; the flexible frame costs ~20 CPU-s
per braking run, its full table is experiments/control/frame_table.py and docs/envs.md)
on the braking scenario ``brake-mean`` (43.2 -> 3 km/h at 1.6 m/s^2, mean mu, 1 mrad
antisymmetric kick, seeded sensor noise; ~6 CPU-s per run): uncontrolled, the passive
Designs 2 and 3, the washout LQR on the four individual cylinder pressures (the best
model-based controller there; the LQG and high/low mu are in docs/envs.md), and every
shipped four-magnet RL policy
(``controllers/rl/policies/*``, exported MLPs, no pickle; trained on constant-speed
windows only, so the braking runs are scenarios they were not trained on).

Braking-force contract: the best policy counts as a damping success only at F_B,eq within
2 % of the demand (the vibration-free steady force along the stop); the project target
(not a thesis item) is >= 90 % of the best model-based controller's reduction of the F_B
vibration RMS.
"""

from __future__ import annotations

from typing import Any

from mtbctl.report.registry import (
    Comparison,
    ReportContext,
    SectionResult,
    register_section,
    write_csv,
)

__all__ = ["MODEL_ROWS", "lever4_active"]

MODEL_ROWS = ("none", "design-d2", "design-d3", "lqr-pressure-hp")
"""Model-based and passive rows of the section."""

CONTRACT_TOL = 0.02
"""|F_B,eq / demand - 1| within which a controller keeps the braking-force contract."""


@register_section("lever4_control", "Four-magnet active vs passive, with RL (lever model, "
                  "braking)", 82)
def lever4_active(ctx: ReportContext) -> SectionResult:
    """Harness runs of :data:`MODEL_ROWS` and the shipped four-magnet policies."""
    from controllers.evaluation import evaluate, metrics_table
    from controllers.rl.policy import register_policy
    from mtbctl.report.control import bar_chart, markdown_table
    from mtbctl.report.rl import find_policies, policy_roots

    title = "Four-magnet active vs passive, with RL (lever model, braking)"
    scenarios = ["brake-mean"]
    pols = find_policies(policy_roots(), "four-magnet-lever", "pressure-individual")
    rl_rows = [(register_policy(name, f), name) for name, f in pols]
    rows: list[dict[str, Any]] = []
    for sc in scenarios:
        for c in (*MODEL_ROWS, *(k for k, _ in rl_rows)):
            r = evaluate(c, sc, "four-magnet-lever", speed_range=False,
                         sample_time=2e-3 if c.startswith("rl-") else 1e-3)
            rows.append({**metrics_table([r])[0], "status": "ok",
                         "reduction": 1.0 - r.metrics["F_B_vib_rms"]
                         / r.baseline["F_B_vib_rms"]})
    figs = [bar_chart(rows, ctx.out / f"lever4_control_{sc}.png", sc,
                      title=f"four-magnet lever, active vs passive with RL, scenario {sc}")
            for sc in scenarios]
    cols = ["scenario", "controller", "F_B_vib_rms", "F_B_vib_pp", "F_B_eq", "F_B_eq_ratio",
            "stop_contact_lost_s", "dp_rms_bar", "saturated_s", "reduction"]
    csv = write_csv(ctx.out / "lever4_control.csv", cols,
                    [[r[c] for r in rows] for c in cols])
    md = ("Nonlinear braking runs of the four-magnet lever model (controllers/evaluation.py, "
          "seeded sensor noise; RL policies at their 2 ms sample time, model-based at 1 ms). "
          "`F_B_eq_ratio` is F_B,eq over the braking-force demand (the vibration-free "
          "steady force along the stop). RL rows: "
          + (", ".join(f"`{k}` ({name})" for k, name in rl_rows) or "none shipped")
          + ".\n\n" + markdown_table(rows))
    comps = []
    for sc in scenarios:
        here = [r for r in rows if r["scenario"] == sc]
        kept = [r for r in here if abs(r["F_B_eq_ratio"] - 1.0) <= CONTRACT_TOL]
        model = [r for r in kept if r["controller"] in MODEL_ROWS and r["controller"] != "none"]
        rl = [r for r in here if r["controller"].startswith("rl-")]
        if not model or not rl:
            continue
        best_m = max(model, key=lambda r: r["reduction"])
        rl_ok = [r for r in rl if abs(r["F_B_eq_ratio"] - 1.0) <= CONTRACT_TOL]
        best_rl = max(rl_ok or rl, key=lambda r: r["reduction"])
        share = best_rl["reduction"] / best_m["reduction"]
        kept_rl = bool(rl_ok)
        verdict = ("target met" if share >= 0.9 and kept_rl else
                   "target not met: " + ("F_B,eq outside 2 % of the demand" if not kept_rl
                                         else "smaller reduction"))
        md += (f"\n{sc}: best RL `{best_rl['controller']}` {best_rl['F_B_vib_rms']:.0f} N "
               f"(F_B,eq/demand {best_rl['F_B_eq_ratio']:.3f}) against the best model-based "
               f"`{best_m['controller']}` {best_m['F_B_vib_rms']:.0f} N: {100 * share:.1f} % "
               "of its reduction.\n")
        comps.append(Comparison(
            f"four-magnet lever, {sc}: best RL policy's share of the best model-based "
            "reduction of F_B vibration RMS", f"{100 * share:.1f} % (F_B,eq/demand "
            f"{best_rl['F_B_eq_ratio']:.3f})", "≥ 90 % at F_B,eq within 2 % of the demand",
            "project target (docs/envs.md)", verdict, kind="control"))
    return SectionResult(title, md, figs, [csv], comps)
