"""Train RL damping policies and compare them with LQR/LQG and the passive designs.

For each (algorithm, env) of the study: train with ``controllers.rl.train`` (defaults of
controllers/rl/defaults.toml, small budgets), then evaluate the exported policy with the
evaluation harness (controllers/evaluation.py, scenario ``nominal``: Table 4.1 at 2 m/s
started on the limit cycle, seeded sensor noise, metrics of plant/metrics.py) beside
``none``, ``lqr-voltage``, ``lqg-voltage``, ``lqr-pressure`` and the passive designs
``design-d1``/``design-d2``. Writes ``results.json``, ``results.md`` and one learning curve
per run to ``--out``.

Run: ``python experiments/rl/compare.py --out experiments/rl/out [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from controllers.errors import DesignError
from controllers.evaluation import evaluate
from controllers.rl.policy import register_policy
from controllers.rl.train import train
from plant.atomic_io import atomic_write_json, atomic_write_text
from plant.errors import ModelError

__all__ = ["RUNS", "main"]

RUNS = (
    # name, algo, env id, model of the harness, steps, env kwargs
    ("ppo-single-voltage", "ppo", "mtb/SingleVoltage-v0", "single", 150_000, {}),
    ("sac-single-voltage", "sac", "mtb/SingleVoltage-v0", "single", 10_000, {}),
    ("ppo-double-voltage", "ppo", "mtb/DoubleVoltage-v0", "double-series", 150_000, {}),
    ("sac-double-voltage", "sac", "mtb/DoubleVoltage-v0", "double-series", 10_000, {}),
    ("ppo-single-pressure", "ppo", "mtb/SinglePressure-v0", "single", 150_000, {}),
    # with a history of 4 observations (rates visible to the MLP) and twice the budget
    ("ppo-single-voltage-stack4", "ppo", "mtb/SingleVoltage-v0", "single", 300_000,
     {"obs_stack": 4}),
    ("ppo-double-voltage-stack4", "ppo", "mtb/DoubleVoltage-v0", "double-series", 300_000,
     {"obs_stack": 4}),
)
BASELINES = ("none", "lqr-voltage", "lqg-voltage", "lqr-pressure", "design-d1", "design-d2")
KEYS = ("F_B_vib_rms", "F_B_vib_pp", "F_B_eq", "u_min", "u_max", "p_rms_bar",
        "closed_loop_max_re")


def _row(run, name: str) -> dict:
    m = run.metrics
    return {"controller": name, **{k: m.get(k, float("nan")) for k in KEYS},
            "vib_reduction": 1.0 - m["F_B_vib_rms"] / run.baseline["F_B_vib_rms"],
            "F_B_steady": run.info["F_B_steady"]}


def main(argv: list[str] | None = None) -> dict:
    """Run the study; returns the results dict."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("experiments/rl/out"))
    ap.add_argument("--quick", action="store_true", help="a tenth of the budgets")
    ap.add_argument("--only", nargs="*", help="run names to train")
    args = ap.parse_args(argv)
    results: dict = {"runs": {}, "tables": {}}
    partial = args.out / "runs.json"
    if partial.exists():  # resume: runs already trained and evaluated are kept
        results["runs"] = json.loads(partial.read_text())
    for name, algo, env_id, model, steps, kw in RUNS:
        if (args.only and name not in args.only) or name in results["runs"]:
            continue
        n = max(steps // 10, 5000) if args.quick else steps
        t0 = time.perf_counter()
        res = train(algo, env_id, n, 0, args.out / name, env_kwargs=kw, progress=False,
                    eval_every=max(n // 10, 2000))
        # the best policy on the training evaluation seeds (1000-1004 of the env); the
        # harness scenario below is a different run (its own start, sensor noise)
        key = register_policy(name, res.files["best_policy"])
        run = evaluate(key, "nominal", model, sample_time=0.002, speed_range=True)
        results["runs"][name] = {
            "algo": algo, "env_id": env_id, "steps": res.steps,
            "train_time_s": res.train_time_s, "wall_time_s": time.perf_counter() - t0,
            "untrained_return": res.untrained["mean_return"],
            "final_return": res.final["mean_return"], "best_return": res.best_return,
            "harness": _row(run, key), "curve": str(res.files["curve_png"]),
        }
        print(json.dumps({name: results["runs"][name]}, default=float), flush=True)
        atomic_write_json(partial, results["runs"])
    for model in sorted({r[3] for r in RUNS}):
        rows = []
        for c in BASELINES:
            try:
                rows.append(_row(evaluate(c, "nominal", model, sample_time=0.002), c))
            except (DesignError, ModelError) as exc:  # e.g. LQR not stabilisable
                rows.append({"controller": c, "error": str(exc)})
                print(model, c, "failed:", exc, flush=True)
        rows += [v["harness"] for k, v in results["runs"].items()
                 if next(r for r in RUNS if r[0] == k)[3] == model]
        for r in rows:
            print(model, r, flush=True)
        results["tables"][model] = rows
    atomic_write_json(args.out / "results.json", results)
    lines = []
    for model, rows in results["tables"].items():
        lines.append(f"### {model}, scenario nominal (harness)\n")
        lines.append("| controller | F_B_vib_rms (N) | reduction | F_B_eq (N) | u min..max (V) "
                     "| max Re cl (1/s) |")
        lines.append("|---|---|---|---|---|---|")
        for r in rows:
            if "error" in r:
                lines.append(f"| {r['controller']} | design failed: {r['error'][:70]} "
                             "| | | | |")
                continue
            cl = r["closed_loop_max_re"]
            lines.append(f"| {r['controller']} | {r['F_B_vib_rms']:.0f} | "
                         f"{100 * r['vib_reduction']:.0f} % | {r['F_B_eq']:.0f} | "
                         f"{r['u_min']:.0f}..{r['u_max']:.0f} | "
                         f"{cl if not np.isfinite(cl) else round(cl, 2)} |")
        lines.append("")
    atomic_write_text(args.out / "results.md", "\n".join(lines))
    print("\n".join(lines))
    return results


if __name__ == "__main__":
    main()
