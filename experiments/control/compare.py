"""Active vs passive: every controller and passive design on the scenario set.

Voltage LQR vs pressure LQR vs LQG vs scheduled vs Designs 1-2 (and the virtual damper)
on the single and double models, in nonlinear simulation (controllers/evaluation.py),
with the uncontrolled baseline of each scenario; plus the closed-loop max Re(lambda)
over 5-70 km/h and the robustness of each fixed design to the friction level.

Run: ``python -m experiments.control.compare [--out DIR] [--models single,double-series]
[--scenarios nominal,brake-mean] [--controllers ...]``. Writes ``table.csv``,
``table.md``, ``runs.json``, one time-history PNG per model and scenario and a bar chart
of F_B vibration RMS and F_B,eq per model. Designs 3 (lengthwise series pairs) exists
only for the four-magnet models and is not in this study.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from controllers.catalogue import CONTROLLERS, PASSIVE
from controllers.errors import DesignError
from controllers.evaluation import evaluate, metrics_table
from controllers.scenarios import SCENARIOS
from mtbctl.report.control import bar_chart, markdown_table
from plant.atomic_io import atomic_savefig, atomic_write_text, to_jsonable

DEFAULT_CONTROLLERS = (
    "none", "design-d1", "design-d2", "virtual-damper", "lqr-voltage", "lqr-pressure",
    "lqr-both", "lqg-voltage", "lqg-pressure", "scheduled-voltage", "scheduled-both",
)

COLUMNS = ("model", "scenario", "controller", "F_B_vib_rms", "F_B_vib_pp", "F_B_eq",
           "stop_contact_lost_s", "stopping_distance_m", "u_min", "u_max", "du_rms",
           "dp_rms_bar", "saturated_s", "alpha_amp", "closed_loop_max_re",
           "baseline_F_B_vib_rms", "baseline_F_B_eq", "F_B_steady", "status")


def run_study(models, scenarios, controllers, out: Path, progress: bool = True) -> list[dict]:
    """Evaluate every (model, scenario, controller); return the table rows."""
    from tqdm import tqdm

    rows: list[dict] = []
    runs = []
    jobs = [(m, s, c) for m in models for s in scenarios for c in controllers]
    for m, s, c in tqdm(jobs, desc="active vs passive", disable=not progress):
        try:
            r = evaluate(c, s, m)
        except DesignError as exc:
            rows.append({"model": m, "scenario": s, "controller": c,
                         "status": f"not designable: {str(exc).split(':')[0]}"})
            continue
        runs.append(r)
        row = metrics_table([r])[0]
        row["status"] = "ok"
        rows.append(row)
    _plots(runs, out)
    atomic_write_text(out / "runs.json", json.dumps(to_jsonable(
        [r.summary() for r in runs]), indent=1) + "\n")
    return rows


def _plots(runs, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = sorted({(r.model, r.scenario) for r in runs})
    for model, sc in keys:
        sel = [r for r in runs if r.model == model and r.scenario == sc]
        fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        base = sel[0].sim_baseline
        axes[0].plot(base.t, base["F_B"] / 1e3, color="0.6", lw=0.6, label="none")
        for r in sel:
            if r.controller in ("none",):
                continue
            axes[0].plot(r.sim.t, r.sim["F_B"] / 1e3, lw=0.6, label=r.controller)
            volt = [i for i, n in enumerate(r.sim.input_names) if n == "u_cmd"]
            axes[1].plot(r.sim.t, r.sim.u[:, volt[0]], lw=0.6, label=r.controller)
        axes[0].set_ylabel("F_B (kN)")
        axes[1].set_ylabel("u_cmd (V)")
        axes[1].set_xlabel("t (s)")
        axes[0].legend(fontsize=6, ncol=3)
        axes[0].set_title(f"{model}, {sc}")
        atomic_savefig(fig, out / f"{model}_{sc}.png", dpi=110, bbox_inches="tight")
        plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("experiments-out/control"))
    ap.add_argument("--models", default="single,double-series")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS))
    a = ap.parse_args(argv)
    controllers = a.controllers.split(",")
    bad = [c for c in controllers if c not in CONTROLLERS and c not in PASSIVE]
    if bad:
        print(f"unknown controller(s) {bad}", file=sys.stderr)
        return 2
    a.out.mkdir(parents=True, exist_ok=True)
    rows = run_study(a.models.split(","), a.scenarios.split(","), controllers, a.out)
    lines = [",".join(COLUMNS)]
    for r in rows:
        lines.append(",".join(
            (r[c] if isinstance(r[c], str) else f"{r[c]:.8g}") if r.get(c) is not None
            else "" for c in COLUMNS))
    atomic_write_text(a.out / "table.csv", "\n".join(lines) + "\n")
    atomic_write_text(a.out / "table.md", markdown_table(rows))
    for sc in a.scenarios.split(","):
        bar_chart(rows, a.out / f"bars_{sc}.png", sc)
    print(markdown_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
