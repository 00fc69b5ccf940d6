"""Report section "RL policy": a trained damping policy beside LQR and the open loop.

Looks for exported single-magnet voltage policies (``policy.json`` + ``policy.npz``, or
``best_policy.*``, written by ``mtbctl train`` / controllers/rl/train.py) in

1. ``<out>/rl-policy/`` (trained by ``mtbctl demo --with-rl``),
2. ``controllers/rl/policies/*/``, the policies shipped as package data of
   ``controllers.rl`` (:data:`SHIPPED_DIR`),

registers each with the evaluation harness (controllers.rl.policy.register_policy) and
runs it on the ``nominal`` scenario of the single model (Table 4.1 at 2 m/s started on
the limit cycle, seeded sensor noise, 2 ms hold: the policies' sample time) beside
``lqr-voltage`` and ``none``. The project's target (not a thesis item): the best RL policy
reaches ≥ 90 % of the LQR's vibration reduction at an equal brake force (F_B,eq within
2 % of the LQR's, the braking-force contract of docs/model_notes.md); a policy that wins
by raising the mean voltage, and with it the mean brake force, is reported as such.
A second part runs the single-magnet voltage policies trained under the braking-force
contract (preset thesis-ch5, the ``-v1`` envs' contract reward) on the braking scenario
``brake-mean`` beside ``none`` and the washout LQR ``lqr-voltage-hp``, and judges the best
one at F_B,eq within 2 % of the demand (target ≥ 90 % of the LQR's reduction).
Without a policy the section is skipped with a note, unless ``ctx.options["with_rl"]``
asks to train a small PPO policy (:data:`TRAIN_STEPS` steps, about 1.5 min on 2 cores)
into ``<out>/rl-policy``.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any

import numpy as np

from mtbctl.report.registry import (
    Comparison,
    ReportContext,
    SectionResult,
    register_section,
    write_csv,
)

__all__ = ["FORCE_TOL", "TRAIN_STEPS", "find_policies", "policy_roots", "rl_policy",
           "train_small_policy"]

FORCE_TOL = 0.02
"""Relative F_B,eq band within which two controllers count as braking equally."""


def _equal_force(row: dict, ref: dict) -> bool:
    return abs(row["F_B_eq"] / ref["F_B_eq"] - 1.0) <= FORCE_TOL


def _contract_verdict(row: dict, lqr: dict) -> str:
    if _equal_force(row, lqr):
        return "equal force: comparable"
    if row["F_B_eq"] > lqr["F_B_eq"]:
        return "raises the mean force (higher mean voltage): not a damping success"
    return "lower mean force: brakes less"


def _mean_voltage(run) -> float:
    """Mean source command (V) of a run over its evaluation window."""
    sim = run.sim
    names = [n for n in sim.input_names if n in ("u_cmd", "u_src")]
    if not names:
        return float("nan")
    return float(np.mean(sim.u[:, sim.input_names.index(names[0])]))

TRAIN_STEPS = 300_000
"""PPO steps of ``--with-rl`` training: the budget of the shipped ppo-single-voltage-stack4
run; ~85 s of learning at ~3500 steps/s on 2 cores (100 000 steps: 28 s, 66 % reduction
in the harness)."""
SAMPLE_TIME = 0.002
"""Harness sample time (s): the envs' control period, as in experiments/rl/compare.py."""
TRAINED_DIR = "rl-policy"
"""Sub-directory of the report output that ``--with-rl`` trains into."""

_RL_SPEC = importlib.util.find_spec("controllers.rl")
SHIPPED_DIR = Path(_RL_SPEC.origin if _RL_SPEC and _RL_SPEC.origin else ".").parent / "policies"
"""The shipped policies: package data ``policies/`` of ``controllers.rl`` (located without
importing it, which would import stable-baselines3)."""


def policy_roots(out: Path | None = None) -> list[Path]:
    """Directories whose sub-directories may hold exported policies (existing ones only)."""
    roots: list[Path] = []
    if out is not None:
        roots.append(Path(out))
    roots.append(SHIPPED_DIR)
    seen, uniq = set(), []
    for r in roots:
        key = r.resolve()
        if r.is_dir() and key not in seen:
            seen.add(key)
            uniq.append(r)
    return uniq


def _policy_file(d: Path) -> Path | None:
    for stem in ("best_policy", "policy"):
        if (d / f"{stem}.json").is_file() and (d / f"{stem}.npz").is_file():
            return d / f"{stem}.json"
    return None


def find_policies(roots: list[Path], model: str = "single", actuator: str = "voltage",
                  presets: tuple[str, ...] | None = None) -> list[tuple[str, Path]]:
    """Exported policies for ``model``/``actuator`` under ``roots``: (name, json path).

    ``presets``: only policies trained on one of these parameter presets (the env
    argument ``preset``; ids without one use ``thesis-ch4``).

    Ordered best first by the harness vibration reduction recorded in the root's
    ``runs.json`` (experiments/rl/compare.py), unrecorded ones after, by name.
    """
    found = []
    for root in roots:
        runs = {}
        if (root / "runs.json").is_file():
            try:
                runs = json.loads((root / "runs.json").read_text(encoding="utf-8"))
            except (OSError, json.JSONDecodeError):
                runs = {}
        for d in sorted([root, *(p for p in root.iterdir() if p.is_dir())]):
            f = _policy_file(d)
            if f is None:
                continue
            try:
                meta = json.loads(f.read_text(encoding="utf-8")).get("meta", {})
            except (OSError, json.JSONDecodeError):
                continue
            if meta.get("model") != model or meta.get("actuator") != actuator:
                continue
            trained_on = (meta.get("env_kwargs") or {}).get("preset") or "thesis-ch4"
            if presets is not None and trained_on not in presets:
                continue
            rec = runs.get(d.name, {}).get("harness", {}).get("vib_reduction")
            found.append((d.name, f, -np.inf if rec is None else float(rec)))
    found.sort(key=lambda t: (-t[2], t[0]))
    return [(n, f) for n, f, _ in found]


def train_small_policy(out: Path, steps: int = TRAIN_STEPS, seed: int = 0) -> Path:
    """Train a small PPO voltage policy (obs_stack 4) into ``out``; returns its json."""
    from controllers.rl.train import train

    res = train("ppo", "mtb/SingleVoltage-v0", steps, seed, out,
                env_kwargs={"obs_stack": 4}, progress=None, eval_every=max(steps // 6, 2000))
    return Path(res.files["best_policy"])


@register_section("rl", "RL damping policy vs LQR", 90)
def rl_policy(ctx: ReportContext) -> SectionResult:
    """Evaluate the best available RL policy beside lqr-voltage and none."""
    from controllers.evaluation import evaluate, metrics_table
    from controllers.rl.policy import register_policy
    from mtbctl.report.control import bar_chart, markdown_table

    title = "RL damping policy vs LQR (single magnet, voltage)"
    trained = ctx.out / TRAINED_DIR
    # the policies of this scenario's parameter set (chapter 4); those trained under the
    # braking-force contract on thesis-ch5 are evaluated on their own scenarios
    # (docs/envs.md, "BC-initialised policies")
    cands = find_policies(policy_roots(trained if trained.is_dir() else None),
                          presets=("thesis-ch4",))
    note = ""
    if not cands and ctx.options.get("with_rl"):
        f = train_small_policy(trained)
        note = (f"No shipped policy found: trained PPO for {TRAIN_STEPS} steps (seed 0, "
                f"obs_stack 4) into `{TRAINED_DIR}/`.\n\n")
        cands = [(TRAINED_DIR, f)]
    if not cands:
        return SectionResult(title, (
            "Skipped: no exported single-magnet voltage policy (policy.json + policy.npz) "
            "was found in controllers/rl/policies/ or the output directory. Run `mtbctl demo "
            "--with-rl` to train a small PPO policy (about 1.5 min), or `mtbctl train`.\n"))
    rows: list[dict[str, Any]] = []
    r: Any  # an evaluation run here, a table row further down
    for c in ("none", "lqr-voltage"):
        r = evaluate(c, "nominal", "single", ctx.params, sample_time=SAMPLE_TIME)
        rows.append({**metrics_table([r])[0], "status": "ok",
                     "vib_reduction": 1.0 - r.metrics["F_B_vib_rms"]
                     / r.baseline["F_B_vib_rms"]})
    u_mean = {}
    for name, f in cands:
        key = register_policy(name, f)
        r = evaluate(key, "nominal", "single", ctx.params, sample_time=SAMPLE_TIME)
        rows.append({**metrics_table([r])[0], "status": "ok",
                     "vib_reduction": 1.0 - r.metrics["F_B_vib_rms"]
                     / r.baseline["F_B_vib_rms"], "file": str(f)})
        u_mean[rows[-1]["controller"]] = _mean_voltage(r)
    png = bar_chart(rows, ctx.out / "rl_bars.png", "nominal",
                    title="RL policies beside the voltage LQR and the open loop "
                          "(single magnet, scenario nominal)")
    cols = ["controller", "F_B_vib_rms", "vib_reduction", "F_B_eq", "F_B_steady", "u_min",
            "u_max", "closed_loop_max_re"]
    csv = write_csv(ctx.out / "rl_table.csv", cols, [[r[c] for r in rows] for c in cols])
    lqr = rows[1]
    # best: largest reduction among the policies at equal F_B,eq (within 2 % of the
    # LQR's, the braking-force contract); if none is, the largest reduction overall
    keep = [r for r in rows[2:] if _equal_force(r, lqr)] or rows[2:]
    rl = max(keep, key=lambda r: r["vib_reduction"])
    top = max(rows[2:], key=lambda r: r["vib_reduction"])
    ratio = rl["vib_reduction"] / lqr["vib_reduction"]
    equal = _equal_force(rl, lqr)
    met = ratio >= 0.9 and equal
    raised = rl["F_B_eq"] > (1 + FORCE_TOL) * lqr["F_B_eq"]
    md = (note + "Policies evaluated (exported MLP, no pickle; controllers/rl/policy.py): "
          + ", ".join(f"`{r['controller']}` ({Path(r['file']).parent.name}/"
                      f"{Path(r['file']).name})" for r in rows[2:])
          + f". Harness scenario `nominal`, {SAMPLE_TIME * 1e3:g} ms hold; `reduction` = "
          "1 − F_B vibration RMS / uncontrolled RMS.\n\n"
          + markdown_table(rows)
          + "\n| controller | reduction |\n|---|---|\n"
          + "".join(f"| {r['controller']} | {100 * r['vib_reduction']:.1f} % |\n" for r in rows)
          + f"\nBest policy {'at equal' if equal else 'found (none at equal)'} F_B,eq "
          f"`{rl['controller']}`: "
          f"{100 * ratio:.1f} % of the LQR's reduction, "
          f"F_B,eq {rl['F_B_eq']:.0f} N vs {lqr['F_B_eq']:.0f} N (LQR), mean voltage "
          f"{u_mean[rl['controller']]:.1f} V (nominal {ctx.params.u_src:g} V). Its voltage spans "
          f"{rl['u_min']:.0f}..{rl['u_max']:.0f} V; the linearised closed loop's max Re(lambda) "
          f"is {rl['closed_loop_max_re']:.3g} 1/s (a nonlinear policy: the linearisation "
          "at the operating point need not be stable even when the run is quiet; a higher "
          "F_B,eq than the steady value comes from a higher mean voltage).\n")
    md += (f"\nIts residual F_B vibration RMS is {rl['F_B_vib_rms']:.0f} N against the LQR's "
           f"{lqr['F_B_vib_rms']:.3g} N: the share of the reduction hides a "
           f"{rl['F_B_vib_rms'] / max(lqr['F_B_vib_rms'], 1e-9):.0f}-fold larger residual.\n")
    md += ("\nBraking-force contract (F_B,eq within 2 % of the LQR's counts as equal):\n\n"
           "| policy | reduction / LQR's | F_B,eq / LQR's | mean voltage (V) | verdict |\n"
           "|---|---|---|---|---|\n")
    for r in rows[2:]:
        md += (f"| {r['controller']} | {100 * r['vib_reduction'] / lqr['vib_reduction']:.1f} % "
               f"| {r['F_B_eq'] / lqr['F_B_eq']:.3f} | {u_mean[r['controller']]:.1f} | "
               f"{_contract_verdict(r, lqr)} |\n")
    if top is not rl:
        md += (f"\nThe largest reduction overall is `{top['controller']}` "
               f"({100 * top['vib_reduction'] / lqr['vib_reduction']:.1f} % of the LQR's), "
               f"but at F_B,eq {top['F_B_eq']:.0f} N, below the LQR's.\n")
    if met:
        verdict = "target met"
    elif raised:
        verdict = (f"target not met: the policy raises F_B,eq by "
                   f"{100 * (rl['F_B_eq'] / lqr['F_B_eq'] - 1):.0f} % (mean voltage "
                   f"{u_mean[rl['controller']]:.0f} V), not a damping success")
    elif not equal:
        verdict = "target not met: lower F_B,eq than the LQR"
    else:
        verdict = "target not met: smaller reduction"
    contract_md, contract_comp = _contract_part(ctx)
    md += contract_md
    comps = [Comparison(
        "Table 4.1 limit cycle, policies trained before the contract: best RL policy's "
        "share of LQR vibration reduction; F_B,eq vs LQR",
        f"{100 * ratio:.1f} %; {rl['F_B_eq']:.0f} N vs {lqr['F_B_eq']:.0f} N",
        "≥ 90 % at equal F_B,eq (± 2 %)", "project target (docs/model_notes.md)",
        verdict, kind="control")]
    if contract_comp is not None:
        comps.append(contract_comp)
    return SectionResult(title, md, [png], [csv], comps)


CONTRACT_PRESET = "thesis-ch5"
"""Parameter set of the policies trained under the braking-force contract (the ``-v1``
envs' default)."""
CONTRACT_SCENARIO = "brake-mean"
"""Their harness scenario here: braking 43.2 -> 3 km/h at 1.6 m/s^2, mean mu, seeded
sensor noise (not a scenario they were trained on: constant-speed windows)."""
CONTRACT_ROWS = ("none", "lqr-voltage-hp")
"""Model-based rows beside them: the open loop and the washout voltage LQR."""


def _contract_part(ctx: ReportContext) -> tuple[str, Comparison | None]:
    """Markdown and comparison of the single-magnet voltage policies trained under the
    braking-force contract (preset :data:`CONTRACT_PRESET`), on a braking run, beside
    :data:`CONTRACT_ROWS`; ("", None) when no such policy is shipped."""
    from controllers.evaluation import evaluate, metrics_table
    from controllers.rl.policy import register_policy
    from mtbctl.report.control import markdown_table
    from plant.presets import preset

    pols = find_policies(policy_roots(), presets=(CONTRACT_PRESET,))
    if not pols:
        return "", None
    params = preset(CONTRACT_PRESET)
    rows: list[dict[str, Any]] = []
    names = [*CONTRACT_ROWS, *(register_policy(n, f) for n, f in pols)]
    for c in names:
        r = evaluate(c, CONTRACT_SCENARIO, "single", params,
                     sample_time=SAMPLE_TIME if c.startswith("rl-") else 1e-3)
        rows.append({**metrics_table([r])[0], "status": "ok",
                     "reduction": 1.0 - r.metrics["F_B_vib_rms"]
                     / r.baseline["F_B_vib_rms"]})
    ref = rows[1]
    rl_rows = rows[len(CONTRACT_ROWS):]

    def in_contract(r: dict) -> bool:
        return abs(r["F_B_eq_ratio"] - 1.0) <= FORCE_TOL

    keep = [r for r in rl_rows if in_contract(r)] or rl_rows
    best = max(keep, key=lambda r: r["reduction"])
    share = best["reduction"] / ref["reduction"]
    met = share >= 0.9 and in_contract(best)
    md = (f"\nUnder the braking-force contract (policies trained on preset "
          f"`{CONTRACT_PRESET}` with the contract reward, docs/envs.md; harness scenario "
          f"`{CONTRACT_SCENARIO}`, a braking run they were not trained on; "
          "`F_eq/steady` = F_B,eq over the demanded, vibration-free steady force along "
          "the stop):\n\n" + markdown_table(rows)
          + f"\nBest policy{' in contract' if in_contract(best) else ' (none in contract)'}: "
          f"`{best['controller']}`, F_B vibration RMS "
          f"{best['F_B_vib_rms']:.1f} N against the washout LQR's {ref['F_B_vib_rms']:.1f} N "
          f"(open loop {rows[0]['F_B_vib_rms']:.0f} N): {100 * share:.1f} % of its reduction "
          f"at F_B,eq / demand {best['F_B_eq_ratio']:.3f}.\n")
    if met:
        verdict = "target met"
    elif not in_contract(best):
        verdict = "target not met: F_B,eq more than 2 % off the demand"
    else:
        verdict = "target not met: smaller reduction"
    comp = Comparison(
        f"single magnet, {CONTRACT_SCENARIO} ({CONTRACT_PRESET}), under the braking-force "
        "contract: best RL policy's share of the washout LQR's reduction",
        f"{100 * share:.1f} % (F_B,eq/demand {best['F_B_eq_ratio']:.3f})",
        "≥ 90 % at F_B,eq within 2 % of the demand", "project target (docs/envs.md)",
        verdict, kind="control")
    return md, comp
