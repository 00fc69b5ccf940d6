"""RL policies under the braking-force contract: single, double and four-magnet brakes.

Trains PPO and SAC (3 seeds each where the budget allows) with
``controllers.rl.train`` on the ``-v1`` envs (harness actuations, realistic sensors with
noise, contract reward, constant-speed episodes at 5-25 km/h with the mu level drawn per
episode, started on the open-loop limit cycle), records the learning curves' end values,
training CPU and wall times, and writes ``runs.json`` / ``runs.md``. The policies are
evaluated afterwards in the evaluation harness on *braking* scenarios they were not
trained on (``evaluate_lever4``), beside the model-based controllers.

Usage::

    nice python -m experiments.rl.brake4 --group lever4-pressure [--steps 40000]
    nice python -m experiments.rl.brake4 --evaluate       # harness table (lever model)
    python -m experiments.rl.brake4 --table                # render only

Runs are resumable (a finished run directory with ``summary.json`` is skipped).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

from plant.atomic_io import atomic_write_text, to_jsonable

OUT = Path("experiments/rl/out4")

GROUPS: dict[str, tuple[tuple[str, str, str, int, tuple[int, ...]], ...]] = {
    # group: (tag, algo, env id, steps, seeds)
    "lever4-pressure": (
        ("ppo-lever4-p4", "ppo", "mtb/FourLeverPressure4-v1", 40_000, (0, 1, 2)),
        ("sac-lever4-p4", "sac", "mtb/FourLeverPressure4-v1", 6_000, (0, 1, 2)),
    ),
    "lever4-voltage": (
        ("ppo-lever4-d3v2", "ppo", "mtb/FourLeverD3Voltage2-v1", 40_000, (0, 1, 2)),
        ("sac-lever4-d3v2", "sac", "mtb/FourLeverD3Voltage2-v1", 6_000, (0,)),
    ),
    "single": (
        ("ppo-single-v", "ppo", "mtb/SingleVoltage-v1", 40_000, (0, 1, 2)),
    ),
    "double": (
        ("ppo-double-p2", "ppo", "mtb/DoubleSeriesPressure2-v1", 40_000, (0, 1, 2)),
    ),
}
"""Training runs per group (budgets sized for a shared 2-core machine, see docs/envs.md)."""


def run_dir(out: Path, tag: str, seed: int) -> Path:
    """Output directory of one training run."""
    return out / f"{tag}-s{seed}"


def train_group(group: str, out: Path, steps: int | None = None,
                only: str | None = None) -> list[dict]:
    """Train every run of ``group`` not yet finished (``only``: just ``TAG:SEED``);
    return their records."""
    from controllers.rl.train import train

    recs = []
    for tag, algo, env_id, n, seeds in GROUPS[group]:
        for seed in seeds:
            if only is not None and only != f"{tag}:{seed}":
                continue
            d = run_dir(out, tag, seed)
            if not (d / "summary.json").exists():
                c0, t0 = time.process_time(), time.time()
                train(algo, env_id, steps or n, seed, d, progress=False,
                      eval_every=max(2000, (steps or n) // 5))
                atomic_write_text(d / "cpu.json", json.dumps(
                    {"cpu_s": time.process_time() - c0, "wall_s": time.time() - t0}) + "\n")
            recs.append(record(d))
            r = recs[-1]
            print(f"{tag} seed {seed}: return {r['untrained_return']:.1f} -> "
                  f"{r['final_return']:.1f} (best {r['best_return']:.1f}), "
                  f"{r['cpu_s']:.0f} cpu s", flush=True)
    return recs


def record(d: Path) -> dict:
    """One run's summary: learning-curve end values, times, seeds."""
    s = json.loads((d / "summary.json").read_text())
    cpu = json.loads((d / "cpu.json").read_text()) if (d / "cpu.json").exists() else {}
    with open(d / "learning_curve.csv") as fh:
        curve = list(csv.DictReader(fh))
    last = curve[-1]
    return {
        "run": d.name, "algo": s["algo"], "env_id": s["env_id"], "seed": s["seed"],
        "steps": s["steps"], "train_time_s": s["train_time_s"], "steps_per_s": s["steps_per_s"],
        "cpu_s": cpu.get("cpu_s", float("nan")),
        "untrained_return": s["untrained"]["mean_return"],
        "final_return": float(last["mean_return"]), "best_return": s["best_return"],
        "final_F_B_mean": float(last["F_B_mean"]), "F_B_ref": float(last["F_B_ref"]),
        "final_F_B_osc_rms": float(last["F_B_osc_rms"]),
        "untrained_F_B_osc_rms": s["untrained"]["F_B_osc_rms"],
        "untrained_F_B_mean": s["untrained"]["F_B_mean"],
        "policy": str(d / "best_policy.json"),
    }


def runs_markdown(recs: list[dict]) -> str:
    """Learning-curve end values and training times (markdown)."""
    lines = ["| run | steps | cpu s | wall s | return untrained → final (best) | "
             "F_B mean / demand | F_B osc rms N untrained → final |",
             "|---|---|---|---|---|---|---|"]
    for r in recs:
        lines.append(
            f"| {r['run']} | {r['steps']} | {r['cpu_s']:.0f} | {r['train_time_s']:.0f} | "
            f"{r['untrained_return']:.1f} → {r['final_return']:.1f} ({r['best_return']:.1f}) | "
            f"{r['untrained_F_B_mean'] / r['F_B_ref']:.3f} → "
            f"{r['final_F_B_mean'] / r['F_B_ref']:.3f} | "
            f"{r['untrained_F_B_osc_rms']:.0f} → {r['final_F_B_osc_rms']:.0f} |")
    return "\n".join(lines)


def all_records(out: Path) -> list[dict]:
    """Records of every finished run under ``out``."""
    return [record(p.parent) for p in sorted(out.glob("*/summary.json"))]


LEVER4_SCENARIOS = ("brake-mean", "brake-high", "brake-low")
"""Harness braking scenarios of the lever model (43.2 -> 3 km/h at 1.6 m/s^2, 1 mrad
antisymmetric kick): not trained on (training episodes are constant speed)."""

LEVER4_ROWS: tuple[tuple[str, str, bool], ...] = (
    ("none", "none", False),
    ("design-d2", "design-d2", False),
    ("design-d3", "design-d3", False),
    ("lqr-pressure", "lqr-pressure", False),
    ("lqr-pressure-hp", "lqr-pressure-hp", False),
    ("lqg-pressure", "lqg-pressure", False),
    ("d3+lqr-voltage-hp per loop", "design-d3+lqr-voltage-hp", True),
)
"""Model-based rows of the lever table: (label, harness name, one converter per loop)."""


def evaluate_lever4(out: Path, policies: dict[str, str], rows=LEVER4_ROWS,
                    scenarios=LEVER4_SCENARIOS, seed: int = 0) -> list[dict]:
    """Harness runs on ``four-magnet-lever`` (stored as ``eval/<scenario>__<label>.json``).

    RL rows run at their own 2 ms sample time; ``policies`` maps a row label to a
    ``policy.json``.
    """
    from controllers.errors import DesignError
    from controllers.evaluation import evaluate
    from controllers.rl.policy import register_policy
    from plant.errors import ModelError

    todo = list(rows)
    for label, path in policies.items():
        todo.append((label, register_policy(label.removeprefix("rl-"), path), False))
    recs = []
    for sc in scenarios:
        for label, name, loops in todo:
            f = out / "eval" / f"{sc}__{label.replace(' ', '_').replace('+', '_')}.json"
            if f.exists():
                recs.append(json.loads(f.read_text()))
                continue
            c0 = time.process_time()
            rec = {"scenario": sc, "label": label, "controller": name, "seed": seed}
            try:
                r = evaluate(name, sc, "four-magnet-lever", seed=seed, loop_sources=loops,
                             sample_time=2e-3 if name.startswith("rl-") else 1e-3)
            except (DesignError, ModelError) as exc:
                rec["status"] = f"not run: {exc}"
            else:
                rec.update(status="ok", metrics=dict(r.metrics), baseline=dict(r.baseline),
                           F_B_demand=float(r.info["F_B_steady"]),
                           cpu_s=time.process_time() - c0)
            atomic_write_text(f, json.dumps(to_jsonable(rec), indent=1) + "\n")
            recs.append(rec)
            m = rec.get("metrics", {})
            print(f"{sc} {label}: vib {m.get('F_B_vib_rms', float('nan')):.1f} N", flush=True)
    return recs


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--group", action="append", default=[], choices=list(GROUPS))
    ap.add_argument("--steps", type=int, default=None, help="override every budget")
    ap.add_argument("--only", default=None, metavar="TAG:SEED",
                    help="train only this run of the groups (parallel processes)")
    ap.add_argument("--table", action="store_true", help="only render runs.md")
    ap.add_argument("--evaluate", action="append", default=[], metavar="LABEL=POLICY",
                    help="harness runs on the lever model with these policies (repeatable;"
                         " 'none' for the model-based rows only)")
    a = ap.parse_args(argv)
    if not a.table:
        for g in a.group:
            train_group(g, a.out, a.steps, a.only)
    if a.evaluate:
        pols = dict(e.split("=", 1) for e in a.evaluate if "=" in e)
        evaluate_lever4(a.out, pols)
    recs = all_records(a.out)
    atomic_write_text(a.out / "runs.json", json.dumps(to_jsonable(recs), indent=1) + "\n")
    md = runs_markdown(recs)
    atomic_write_text(a.out / "runs.md", md + "\n")
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
