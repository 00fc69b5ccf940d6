"""Report section "four-magnet brake: active vs passive" for ``mtbctl demo``.

Computed live on the four-magnet *lever* model (``four-magnet-lever``, preset
``thesis-ch5-lever4``; nonlinear braking 43.2 -> 3 km/h at 1.6 m/s^2 on mean mu, 1 mrad
antisymmetric kick, seeded sensor noise): uncontrolled, the passive Designs 2 and 3, the
washed-out LQR on the four individual cylinder pressures and the shipped RL policy
(trained on constant-speed episodes, so the braking run is a scenario it was not
trained on). The flexible-frame table is too slow for a demo (tens of seconds per run);
its precomputed results (``experiments/control/results/frame_table/table.json``,
reproduced by ``python -m experiments.control.frame_table``) are shown below the live
table and labelled as such.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mtbctl.report.registry import Comparison, ReportContext, SectionResult, register_section

__all__ = ["LIVE_ROWS", "PRECOMPUTED", "four_magnet_table", "shipped_policy"]

LIVE_ROWS = ("none", "design-d2", "design-d3", "lqr-pressure-hp")
"""Model-based rows computed live (evaluation-harness names)."""

SCENARIO = "brake-mean"
MODEL = "four-magnet-lever"
PRECOMPUTED = (Path(__file__).resolve().parents[2] / "experiments" / "control" / "results"
               / "frame_table" / "table.json")
"""Frame results written by experiments/control/frame_table.py."""


def shipped_policy() -> Path | None:
    """The shipped four-magnet lever policy (``policy.json``), if any."""
    from controllers.rl.shipped import shipped_policies

    pols = shipped_policies(model=MODEL)
    return pols[0] if pols else None


def _fmt(v, d: int = 4) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "–"
    return f"{v:.{d}g}"


def four_magnet_table(params=None) -> list[dict]:
    """Live rows: model-based controllers and the shipped RL policy on the lever model."""
    from controllers.evaluation import evaluate
    from controllers.rl.policy import register_policy

    names = list(LIVE_ROWS)
    pol = shipped_policy()
    if pol is not None:
        names.append(register_policy(pol.parent.name, pol))
    rows = []
    for name in names:
        rl = name.startswith("rl-")
        r = evaluate(name, SCENARIO, MODEL, params, sample_time=2e-3 if rl else 1e-3,
                     speed_range=False)
        rows.append({"controller": name, **r.metrics, "F_B_demand": r.info["F_B_steady"],
                     "policy": str(pol) if rl else None})
    return rows


def _markdown(rows: list[dict]) -> str:
    lines = ["| controller | vib rms N | vib p-p N | F_eq/dem | lost s | dp rms bar | "
             "sat s |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['controller']} | {_fmt(r['F_B_vib_rms'])} | "
                     f"{_fmt(r['F_B_vib_pp'])} | {r['F_B_eq'] / r['F_B_demand']:.3f} | "
                     f"{_fmt(r['stop_contact_lost_s'], 3)} | {_fmt(r['dp_rms_bar'], 3)} | "
                     f"{_fmt(r['saturated_s'], 3)} |")
    return "\n".join(lines) + "\n"


def _frame_markdown() -> str:
    if not PRECOMPUTED.is_file():
        return ("(no precomputed frame table found; run `python -m "
                "experiments.control.frame_table`)\n")
    from experiments.control.frame_table import table_markdown

    runs = json.loads(PRECOMPUTED.read_text(encoding="utf-8"))["runs"]
    return table_markdown(runs) + "\n"


@register_section("control4", "Four-magnet brake: active vs passive, with RL", 85)
def four_magnet_section(ctx: ReportContext) -> SectionResult:
    """Live lever table + the precomputed frame table (see the module docstring)."""
    from mtbctl.report.registry import write_csv

    rows = four_magnet_table()
    csv = ctx.out / "control4_table.csv"
    cols = ["controller", "F_B_vib_rms", "F_B_vib_pp", "F_B_eq", "F_B_demand",
            "stop_contact_lost_s", "dp_rms_bar", "saturated_s"]
    write_csv(csv, cols, [[r[c] for r in rows] for c in cols])
    by = {r["controller"]: r for r in rows}
    rl = [r for r in rows if r["controller"].startswith("rl-")]
    md = ("Live, four-magnet lever model, braking 43.2 → 3 km/h on mean μ "
          "(controllers/evaluation.py; noise seed 0). `F_eq/dem` = F_B,eq over the "
          "demanded force (the vibration-free steady states along v(t)).\n\n"
          + _markdown(rows)
          + (f"\nRL row: shipped policy `{rl[0]['policy']}` (trained on constant-speed "
             "episodes; this braking run was not in its training).\n" if rl else
             "\nNo shipped four-magnet RL policy was found.\n")
          + "\n**Precomputed** flexible-frame table (`python -m "
            "experiments.control.frame_table`, seed 0):\n\n" + _frame_markdown())
    comps = []
    base = by["none"]
    best_mb = min((by[n] for n in LIVE_ROWS if n != "none"), key=lambda r: r["F_B_vib_rms"])
    if rl:
        red_rl = 1 - rl[0]["F_B_vib_rms"] / base["F_B_vib_rms"]
        red_mb = 1 - best_mb["F_B_vib_rms"] / base["F_B_vib_rms"]
        ok = red_rl >= 0.9 * red_mb and abs(rl[0]["F_B_eq"] / rl[0]["F_B_demand"] - 1) <= 0.02
        comps.append(Comparison(
            "RL vs best model-based: vibration reduction (lever, brake-mean)",
            f"{red_rl:.1%} vs {red_mb:.1%} ({best_mb['controller']})",
            "≥ 90 % of the best model-based reduction at F_B,eq within 2 %", "docs/envs.md",
            "met" if ok else "not met"))
    return SectionResult("Four-magnet brake: active vs passive, with RL", md, [], [csv], comps)
