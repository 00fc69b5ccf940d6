"""Report section "four-magnet frame: active damping on the e_z / mu envelope".

The flexible frame (``four-magnet``, preset ``thesis-ch5-frame``) costs 10-40 CPU-s per
braking run, and its evaluation table (experiments/control/frame_table.py: eight braking
runs 43.2 -> 3 km/h at 1.6 m/s^2 from a 0.1 mm asym2 nudge, e_z 0.2-1.0 mm, low / mean /
high mu, times about twenty controllers) about an hour: too long for the demo. The
section therefore shows the stored harness runs, shipped as package data
(:data:`SUMMARY_FILE`, written by ``python -m experiments.control.frame_table --table
--summary mtbctl/report/frame_active_table.json``), and says at which commit they were
made. Shipped frame policies missing from the stored runs are listed as such.

What it checks (project targets, not thesis items, docs/envs.md):

- nominal cell (e_z 0.45 mm, mean mu): the best RL policy's share of the best
  model-based reduction of the F_B vibration RMS, >= 90 % at F_B,eq within 2 % of the
  demand;
- the e_z / mu envelope: the best RL policy keeps the contract and the stop contact on
  every run and has a lower worst-case vibration than every fixed-gain linear controller
  run on the same scenarios.
"""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

import numpy as np

from mtbctl.report.registry import (
    Comparison,
    ReportContext,
    SectionResult,
    register_section,
    write_csv,
)
from plant.atomic_io import atomic_savefig

__all__ = ["SUMMARY_FILE", "frame_active", "worst_cases"]

SUMMARY_FILE = "frame_active_table.json"
"""Stored summary of the frame evaluation table (package data of mtbctl.report)."""

CONTRACT_TOL = 0.02
"""|F_B,eq / demand - 1| within which a controller keeps the braking-force contract."""

CLASS_ORDER = ("passive", "fixed-gain linear", "scheduled", "other", "rl")

TITLE = "Four-magnet frame: active damping on the e_z / μ envelope (stored runs)"


def _load() -> dict | None:
    try:
        return json.loads(resources.files("mtbctl.report").joinpath(SUMMARY_FILE)
                          .read_text("utf-8"))
    except (FileNotFoundError, ValueError):
        return None


def worst_cases(doc: dict) -> list[dict[str, Any]]:
    """Per controller of the summary ``doc``: its class, the runs by scenario, the worst
    vibration RMS, the largest |F_B,eq / demand - 1| and lost stop contact over the
    scenarios it ran, and whether it ran all of them."""
    names = [s["name"] for s in doc["scenarios"]]
    out: dict[str, dict[str, Any]] = {}
    for r in doc["rows"]:
        d = out.setdefault(r["label"], {"label": r["label"], "class": r["class"], "runs": {}})
        d["runs"][r["scenario"]] = r
    for d in out.values():
        runs = list(d["runs"].values())
        d["worst_vib_rms"] = max(r["F_B_vib_rms"] for r in runs)
        d["worst_force_dev"] = max(abs(r["F_B_eq_ratio"] - 1.0) for r in runs)
        d["worst_lost_s"] = max(r["stop_contact_lost_s"] for r in runs)
        d["complete"] = all(n in d["runs"] for n in names)
        d["in_contract"] = (d["worst_force_dev"] <= CONTRACT_TOL and d["worst_lost_s"] == 0)
    return sorted(out.values(), key=lambda d: (CLASS_ORDER.index(d["class"])
                                               if d["class"] in CLASS_ORDER else 9,
                                               d["worst_vib_rms"]))


def _cell(r: dict | None) -> str:
    if r is None:
        return "–"
    flag = "" if abs(r["F_B_eq_ratio"] - 1.0) <= CONTRACT_TOL else "*"
    lost = "†" if r["stop_contact_lost_s"] > 0 else ""
    return f"{r['F_B_vib_rms']:.4g}{flag}{lost}"


def _markdown(doc: dict, rows: list[dict]) -> str:
    short = [s["name"].replace("frame-brake-", "") for s in doc["scenarios"]]
    head = ("| controller | class | " + " | ".join(short) + " | worst | max abs(F_eq/dem − 1) "
            "| max lost s |")
    lines = [head, "|---|---|" + "---|" * (len(short) + 3)]
    for d in rows:
        cells = [_cell(d["runs"].get(s["name"])) for s in doc["scenarios"]]
        worst = f"{d['worst_vib_rms']:.4g}" + ("" if d["complete"] else " (partial)")
        lines.append(f"| {d['label']} | {d['class']} | " + " | ".join(cells)
                     + f" | {worst} | {d['worst_force_dev']:.3f} | {d['worst_lost_s']:.3g} |")
    unc = doc.get("uncontrolled_vib_rms", {})
    lines.append("| uncontrolled reference | – | " + " | ".join(
        f"{unc[s['name']]:.4g}" if s["name"] in unc else "–" for s in doc["scenarios"])
        + " | | | |")
    return "\n".join(lines)


def _chart(rows: list[dict], path) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = {"passive": "0.6", "fixed-gain linear": "tab:blue", "scheduled": "tab:green",
               "rl": "tab:red", "other": "tab:purple"}
    fig, ax = plt.subplots(figsize=(10, 4.2))
    x = np.arange(len(rows))
    worst = np.array([d["worst_vib_rms"] for d in rows])
    ax.bar(x, worst, color=[colours.get(d["class"], "k") for d in rows], edgecolor="k",
           linewidth=0.4)
    for j, d in enumerate(rows):
        if not d["in_contract"]:
            ax.annotate("*", (x[j], worst[j]), ha="center", va="bottom")
    ax.set_yscale("log")
    ax.set_xticks(x, [d["label"] for d in rows], rotation=60, ha="right", fontsize=7)
    ax.set_ylabel("worst-case F_B vibration RMS (N)")
    ax.set_title("four-magnet frame, braking runs on the e_z / μ envelope: worst case per "
                 "controller (* = contract or stop contact lost)", fontsize=9)
    for cls, c in colours.items():
        if any(d["class"] == cls for d in rows):
            ax.bar([np.nan], [np.nan], color=c, label=cls)
    ax.legend(fontsize=7)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def _nominal(doc: dict, rows: list[dict]) -> Comparison | None:
    cell = doc["scenarios"][0]["name"]
    unc = doc["uncontrolled_vib_rms"][cell]
    here = [(d, d["runs"][cell]) for d in rows if cell in d["runs"]]
    kept = [(d, r) for d, r in here if abs(r["F_B_eq_ratio"] - 1) <= CONTRACT_TOL
            and r["stop_contact_lost_s"] == 0]
    model = [(d, r) for d, r in kept if d["class"] not in ("rl", "passive")]
    rl = [(d, r) for d, r in kept if d["class"] == "rl"]
    if not model or not rl:
        return None
    bm, rm = min(model, key=lambda t: t[1]["F_B_vib_rms"]), min(rl, key=lambda t: t[1]
                                                                    ["F_B_vib_rms"])
    share = (unc - rm[1]["F_B_vib_rms"]) / (unc - bm[1]["F_B_vib_rms"])
    return Comparison(
        f"four-magnet frame, {cell.replace('frame-brake-', '')}: best RL policy's share of "
        "the best model-based reduction of F_B vibration RMS",
        f"{100 * share:.1f} % (`{rm[0]['label']}` {rm[1]['F_B_vib_rms']:.1f} N against "
        f"`{bm[0]['label']}` {bm[1]['F_B_vib_rms']:.1f} N)",
        "≥ 90 % at F_B,eq within 2 % of the demand", "project target (docs/envs.md)",
        "target met" if share >= 0.9 else "target not met", kind="control")


def _envelope(rows: list[dict]) -> Comparison | None:
    rl = [d for d in rows if d["class"] == "rl" and d["complete"]]
    fixed = [d for d in rows if d["class"] == "fixed-gain linear" and d["complete"]]
    if not rl or not fixed:
        return None
    ok = [d for d in rl if d["in_contract"]]
    best = min(ok or rl, key=lambda d: d["worst_vib_rms"])
    ref = min(fixed, key=lambda d: d["worst_vib_rms"])
    met = bool(ok) and best["worst_vib_rms"] < ref["worst_vib_rms"]
    why = ("" if met else ": contract or stop contact lost" if not ok else
           ": higher worst case")
    return Comparison(
        "four-magnet frame, e_z / μ envelope: best RL policy's worst-case F_B vibration "
        "RMS against the best fixed-gain linear controller's",
        f"`{best['label']}` {best['worst_vib_rms']:.1f} N against `{ref['label']}` "
        f"{ref['worst_vib_rms']:.1f} N", "lower, no lost stop contact, F_B,eq within 2 %",
        "project target (docs/envs.md)", ("target met" if met else "target not met") + why,
        kind="control")


@register_section("frame_active", TITLE, 83)
def frame_active(ctx: ReportContext) -> SectionResult:
    """Worst-case table, chart and target checks from the stored frame runs."""
    from mtbctl.report.rl import find_policies, policy_roots

    doc = _load()
    if doc is None:
        return SectionResult(TITLE, "The stored frame evaluation table is not available "
                             "(run `python -m experiments.control.frame_table --summary "
                             f"mtbctl/report/{SUMMARY_FILE}`).")
    rows = worst_cases(doc)
    fig = _chart(rows, ctx.out / "frame_active_worst.png")
    cols = ["controller", "class", "scenario", "F_B_vib_rms", "F_B_vib_pp", "F_B_eq_ratio",
            "stop_contact_lost_s", "dp_rms_bar", "saturated_s", "closed_loop_max_re"]
    flat = [{"controller": d["label"], **r} for d in rows for r in d["runs"].values()]
    csv = write_csv(ctx.out / "frame_active.csv", cols,
                    [[np.nan if r.get(c) is None else r[c] for r in flat] for c in cols])
    shipped = {f"rl-{n}" for n, _ in find_policies(policy_roots(), "four-magnet",
                                                   "pressure-individual")}
    missing = sorted(shipped - {d["label"] for d in rows})
    md = (f"Stored harness runs of the flexible frame (commit {doc['commit']}, "
          f"{doc['written']}; `python -m experiments.control.frame_table --scenarios all` "
          "re-runs them, about an hour): braking 43.2 → 3 km/h at 1.6 m/s² from a 0.1 mm "
          "asym2 nudge, seeded sensor noise, fixed designs at 20 km/h, mean μ, "
          "e_z = 0.47 mm. F_B vibration RMS in N; `*` = F_B,eq more than 2 % off the "
          "demand (the vibration-free steady force along the stop), `†` = stop contact "
          "lost. Scenarios: " + "; ".join(
              f"`{s['name'].replace('frame-brake-', '')}` "
              f"{'(table cell)' if s['table_cell'] else '(envelope)'}"
              for s in doc["scenarios"]) + ".\n\n" + _markdown(doc, rows) + "\n")
    if missing:
        md += ("\nShipped frame policies not in the stored runs: "
               + ", ".join(f"`{m}`" for m in missing) + ".\n")
    comps = [c for c in (_nominal(doc, rows), _envelope(rows)) if c is not None]
    return SectionResult(TITLE, md, [fig], [csv], comps)
