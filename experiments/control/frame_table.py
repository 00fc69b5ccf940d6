"""The four-magnet evaluation table: every controller on the frame braking scenarios.

Nonlinear braking runs of the flexible four-magnet frame (``four-magnet``, preset
``thesis-ch5-frame``; 43.2 -> 3 km/h at 1.6 m/s^2, 0.1 mm asym2 nudge, seeded sensor
noise) on e_z = 0.45 / 0.8 mm and mean / high mu (the scenarios
``frame-brake-ez045``, ``frame-brake-ez045-high``, ``frame-brake-ez080``,
``frame-brake-ez080-high`` of controllers/scenarios.py). Fixed designs are made at
20 km/h, mean mu, e_z = 0.47 mm, so every run is off its design point.

Rows: uncontrolled, the passive designs D1-D3, LQR / LQG on the four individual cylinder
pressures (with and without the measurement washout ``-hp``), the scheduled pressure
LQR (with and without washout; with it the speed passes unfiltered), the envelope
designs (multi-model ``robust-pressure`` and ``hinf-pressure``, with and without
washout), Design 3 with one converter per electrical loop and a voltage LQR
(washout), and every RL policy given with ``--policy NAME=PATH`` (exported
``policy.json``). ``--scenarios envelope`` runs the braking runs on the rest of the
e_z / mu envelope (:data:`controllers.scenarios.FRAME_ENVELOPE`: e_z 0.2 mm low mu,
0.6 mm high, 1.0 mm high and low) instead of the table's four cells (``table``).
The envelope designs linearise a 90-point grid each; they are designed once per
process (:func:`design_once`) and copied for each run.

Braking-force contract: the brake control unit demands the force of the vibration-free
steady states along v(t) (nominal voltage and cylinder force), so ``F_eq/dem`` is
F_B,eq over that demand; a controller more than 2 % away from it is not compared at
equal brake force (flagged in the table).

Usage::

    nice python -m experiments.control.frame_table [--scenarios table|envelope|all]
        [--rows LABEL,...] [--policy NAME=policy.json]
    python -m experiments.control.frame_table --table   # render only
    python -m experiments.control.frame_table --table \\
        --summary mtbctl/report/frame_active_table.json   # the demo report's summary

Each run is stored as ``runs/<scenario>__<label>.json`` under ``--out``
(resumable: finished runs are skipped unless ``--redo``); ``table.md`` and
``table.json`` are written from the stored runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from controllers.scenarios import FRAME_ENVELOPE, split_scenario_list
from experiments.provenance import git_commit
from plant.atomic_io import atomic_write_text, to_jsonable

SCENARIOS = ("frame-brake-ez045", "frame-brake-ez045-high", "frame-brake-ez080",
             "frame-brake-ez080-high")
"""Scenario names (e_z 0.45 / 0.8 mm x mean / high mu)."""

ROWS: tuple[tuple[str, str, bool], ...] = (
    ("none", "none", False),
    ("design-d1", "design-d1", False),
    ("design-d2", "design-d2", False),
    ("design-d3", "design-d3", False),
    ("lqr-pressure", "lqr-pressure", False),
    ("lqr-pressure-hp", "lqr-pressure-hp", False),
    ("lqr-pressure-pw", "lqr-pressure-pw", False),
    ("lqg-pressure", "lqg-pressure", False),
    ("lqg-pressure-hp", "lqg-pressure-hp", False),
    ("scheduled-pressure", "scheduled-pressure", False),
    ("scheduled-pressure-hp", "scheduled-pressure-hp", False),
    ("robust-pressure", "robust-pressure", False),
    ("robust-pressure-hp", "robust-pressure-hp", False),
    ("hinf-pressure", "hinf-pressure", False),
    ("hinf-pressure-hp", "hinf-pressure-hp", False),
    ("d3+lqr-voltage-hp per loop", "design-d3+lqr-voltage-hp", True),
)
"""(label, evaluation-harness controller name, one converter per loop)."""

FIXED_GAIN_LINEAR = ("lqr-pressure", "lqr-pressure-hp", "lqr-pressure-pw", "lqg-pressure",
                     "lqg-pressure-hp",
                     "robust-pressure", "robust-pressure-hp", "hinf-pressure",
                     "hinf-pressure-hp", "d3+lqr-voltage-hp per loop")
"""Fixed-gain linear controllers (the envelope comparison of RL policies)."""

SUMMARY_PATH = "mtbctl/report/frame_active_table.json"
"""Where the demo report's summary of the stored runs ships (package data)."""

EXPENSIVE_DESIGNS = ("robust-pressure", "hinf-pressure")
"""Harness designs made once per process (:func:`design_once`)."""


def design_once(names=EXPENSIVE_DESIGNS) -> None:
    """Cache the designs of ``names`` in this process: the harness designs every run's
    controller at the same design point (20 km/h, mean mu, e_z = 0.47 mm), and the
    envelope designs linearise a 90-point grid each. Each run gets a deep copy of the
    first design (so no state is shared); the washout variants ``-hp`` look their inner
    design up by name and are cached with it."""
    import copy

    from controllers import catalogue

    for name in names:
        factory = catalogue.CONTROLLERS[name]
        if getattr(factory, "design_once", False):
            continue
        cache: dict = {}

        def make(lp, model, p, Ts, _f=factory, _c=cache):
            key = (model.name, tuple(model.input_names), repr(p), Ts)
            if key not in _c:
                _c[key] = _f(lp, model, p, Ts)
            return copy.deepcopy(_c[key])

        make.design_once = True  # type: ignore[attr-defined]
        catalogue.CONTROLLERS[name] = make

DEFAULT_OUT = Path("experiments/control/results/frame_table")
KEYS = ("F_B_vib_rms", "F_B_vib_pp", "F_B_eq", "stop_contact_lost_s", "u_rms", "du_rms",
        "u_min", "u_max", "p_rms_bar", "dp_rms_bar", "saturated_s", "closed_loop_max_re")


def _safe(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in text)


def _file(out: Path, scenario: str, label: str) -> Path:
    return out / "runs" / f"{_safe(scenario)}__{_safe(label)}.json"


def run_one(scenario: str, label: str, controller: str, loop_sources: bool,
            seed: int = 0, integrator: str = "trapezoidal") -> dict:
    """One nonlinear run as a JSON-ready record (metrics, baseline, demand).

    The closed loop's max Re over 5-70 km/h is computed at mean mu for the scenario's
    e_z, so only the mean-mu scenarios compute it (the high-mu rows show the same
    value, filled in by :func:`table_markdown`)."""
    from controllers.errors import DesignError
    from controllers.evaluation import evaluate

    t0, c0 = time.time(), time.process_time()
    rec = {"scenario": scenario, "label": label, "controller": controller,
           "loop_sources": loop_sources, "seed": seed, "integrator": integrator}
    try:
        r = evaluate(controller, scenario, "four-magnet", seed=seed,
                     loop_sources=loop_sources, integrator=integrator,
                     speed_range=not label.startswith("rl-")
                     and not scenario.endswith("-high"))
    except DesignError as exc:
        rec["status"] = f"not designable: {exc}"
        return rec
    rec.update(status="ok", metrics=dict(r.metrics), baseline=dict(r.baseline),
               F_B_demand=float(r.info["F_B_steady"]),
               speed_range=r.info.get("speed_range"),
               wall_s=time.time() - t0, cpu_s=time.process_time() - c0)
    return rec


def _fmt(v, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "–"
    return f"{v:.{digits}g}"


def load_runs(out: Path) -> list[dict]:
    """Every stored run record under ``out``."""
    return [json.loads(p.read_text()) for p in sorted((out / "runs").glob("*.json"))]


def table_markdown(runs: list[dict]) -> str:
    """The evaluation table (markdown) and the envelope summary."""
    cols = ("vib rms N", "vib p-p N", "F_eq/dem", "lost s", "u V", "dp rms bar",
            "sat s", "max Re 1/s")
    lines = ["| scenario | controller | " + " | ".join(cols) + " |",
             "|---|---|" + "---|" * len(cols)]
    order = {lab: i for i, (lab, _, _) in enumerate(ROWS)}
    max_re = {(r["scenario"], r["label"]): r["metrics"].get("closed_loop_max_re")
              for r in runs if r["status"] == "ok"}
    scen = (*SCENARIOS, *FRAME_ENVELOPE)
    runs = sorted(runs, key=lambda r: (scen.index(r["scenario"])
                                       if r["scenario"] in scen else 99,
                                       order.get(r["label"], 50), r["label"]))
    for r in runs:
        sc = r["scenario"].replace("frame-brake-", "")
        if r["status"] != "ok":
            lines.append(f"| {sc} | {r['label']} | {r['status'][:60]} |" + " |" * (len(cols) - 1))
            continue
        m = r["metrics"]
        ratio = m["F_B_eq"] / r["F_B_demand"]
        flag = "" if abs(ratio - 1) <= 0.02 else "*"
        volt = (f"{m['u_min']:.0f}–{m['u_max']:.0f}" if np.isfinite(m.get("u_min", np.nan))
                else "–")
        re_ = m.get("closed_loop_max_re",
                    max_re.get((r["scenario"].removesuffix("-high"), r["label"])))
        lines.append(
            f"| {sc} | {r['label']} | {_fmt(m['F_B_vib_rms'])} | {_fmt(m['F_B_vib_pp'])} | "
            f"{ratio:.3f}{flag} | {_fmt(m['stop_contact_lost_s'], 3)} | {volt} | "
            f"{_fmt(m['dp_rms_bar'], 3)} | {_fmt(m['saturated_s'], 3)} | "
            f"{_fmt(re_, 3)} |")
    return "\n".join(lines)


def envelope(runs: list[dict]) -> dict:
    """Worst case over the scenarios per controller: max vibration RMS, max lost
    contact, max |F_eq/dem - 1|, and the scenarios covered."""
    out: dict[str, dict] = {}
    for r in runs:
        if r["status"] != "ok":
            continue
        d = out.setdefault(r["label"], {"worst_vib_rms": 0.0, "worst_lost_s": 0.0,
                                        "worst_force_dev": 0.0, "scenarios": []})
        m = r["metrics"]
        d["worst_vib_rms"] = max(d["worst_vib_rms"], m["F_B_vib_rms"])
        d["worst_lost_s"] = max(d["worst_lost_s"], m["stop_contact_lost_s"])
        d["worst_force_dev"] = max(d["worst_force_dev"], abs(m["F_B_eq"] / r["F_B_demand"] - 1))
        d["scenarios"].append(r["scenario"])
    return out


def envelope_markdown(env: dict) -> str:
    """Worst case over the scenarios (markdown)."""
    lines = ["| controller | scenarios | worst vib rms N | worst lost s | "
             "worst abs(F_eq/dem − 1) |", "|---|---|---|---|---|"]
    for lab, d in env.items():
        lines.append(f"| {lab} | {len(d['scenarios'])} | {_fmt(d['worst_vib_rms'])} | "
                     f"{_fmt(d['worst_lost_s'], 3)} | {d['worst_force_dev']:.3f} |")
    return "\n".join(lines)


def write_table(out: Path) -> str:
    """Render ``table.md`` / ``table.json`` from the stored runs; return the markdown."""
    runs = load_runs(out)
    env = envelope([r for r in runs if r["scenario"] in SCENARIOS])
    md = table_markdown(runs) + "\n\nWorst case over the table's four cells:\n\n" + \
        envelope_markdown(env) + "\n"
    doc: dict = {"runs": runs, "envelope": env}
    if any(r["scenario"] not in SCENARIOS for r in runs):
        doc["envelope_all"] = env_all = envelope(runs)
        md += ("\nWorst case over every scenario run (the four cells and the envelope "
               "runs):\n\n" + envelope_markdown(env_all) + "\n")
    atomic_write_text(out / "table.md", md)
    atomic_write_text(out / "table.json", json.dumps(to_jsonable(doc), indent=1) + "\n")
    return md


SUMMARY_KEYS = ("F_B_vib_rms", "F_B_vib_pp", "F_B_eq_ratio", "stop_contact_lost_s",
                "dp_rms_bar", "saturated_s", "closed_loop_max_re")
"""Metrics kept per run in the report summary (:func:`summary`)."""


def row_class(label: str) -> str:
    """What a table row is: ``rl``, ``passive``, ``scheduled`` (gain-scheduled over the
    speed), ``fixed-gain linear`` (:data:`FIXED_GAIN_LINEAR`) or ``other``."""
    if label.startswith("rl-"):
        return "rl"
    if label == "none" or (label.startswith("design-") and "+" not in label):
        return "passive"
    if label.startswith("scheduled"):
        return "scheduled"
    return "fixed-gain linear" if label in FIXED_GAIN_LINEAR else "other"


def summary(runs: list[dict]) -> dict:
    """The compact table the demo report shows (``mtbctl/report/frame_active.py``) of the
    table cells and the envelope runs: per run the metrics of :data:`SUMMARY_KEYS`, the
    row class, the uncontrolled run's vibration per scenario, and the commit the runs
    were made at."""
    from controllers.scenarios import scenario_by_name

    scen = [s for s in (*SCENARIOS, *FRAME_ENVELOPE)
            if any(r["scenario"] == s and r["status"] == "ok" for r in runs)]
    # the table cells and the envelope runs (extra checks, e.g. modified scenarios, stay
    # in table.md only)
    ok = [r for r in runs if r["status"] == "ok" and r["scenario"] in scen]
    rows = []
    for r in ok:
        m = r["metrics"]
        rows.append({"label": r["label"], "class": row_class(r["label"]),
                     "scenario": r["scenario"],
                     **{k: m.get(k) for k in SUMMARY_KEYS},
                     "F_B_eq_ratio": m["F_B_eq"] / r["F_B_demand"]})
    return {
        "format": "mtbctl-frame-active-table", "format_version": 1,
        "commit": git_commit("unknown"), "written": time.strftime("%Y-%m-%d", time.gmtime()),
        "scenarios": [{"name": s, "description": scenario_by_name(s).description,
                       "table_cell": s in SCENARIOS} for s in scen],
        "uncontrolled_vib_rms": {s: next(r["baseline"]["F_B_vib_rms"] for r in ok
                                         if r["scenario"] == s) for s in scen},
        "rows": rows,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    ap.add_argument("--scenarios", default="table",
                    help="comma-separated scenario names (with modifiers NAME:key=value,"
                         "..., docs/control.md), or 'table' (the four cells), "
                         "'envelope' (FRAME_ENVELOPE), 'all'")
    ap.add_argument("--rows", default=",".join(lab for lab, _, _ in ROWS),
                    help="labels of ROWS to run (comma separated)")
    ap.add_argument("--policy", action="append", default=[],
                    help="NAME=PATH of an exported policy.json (repeatable): row rl-NAME")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--integrator", default="trapezoidal", choices=("trapezoidal", "cvodes"),
                    help="integration of the runs (default: the frame's fixed-step "
                         "trapezoidal rule, h = 0.1 ms)")
    ap.add_argument("--redo", action="store_true", help="re-run stored runs")
    ap.add_argument("--table", action="store_true", help="only render the table")
    ap.add_argument("--summary", type=Path, default=None,
                    help=f"also write the demo report's summary of the stored runs "
                         f"(the shipped one is {SUMMARY_PATH})")
    a = ap.parse_args(argv)
    rows = []
    for spec in a.policy:  # the policies first: they are what a new run is made for
        from controllers.rl.policy import register_policy

        name, _, path = spec.partition("=")
        key = register_policy(name, path)
        rows.append((key, key, False))
    rows += [r for r in ROWS if r[0] in a.rows.split(",")] if a.rows else []
    groups = {"table": SCENARIOS, "envelope": FRAME_ENVELOPE,
              "all": (*SCENARIOS, *FRAME_ENVELOPE)}
    scenarios = [n for part in split_scenario_list(a.scenarios)
                 for n in groups.get(part, (part,))]
    design_once()
    if not a.table:
        # row by row (the uncontrolled reference runs are cached per scenario), so a
        # row's scenarios are complete before the next row starts
        for label, ctrl, loops in rows:
            for sc in scenarios:
                f = _file(a.out, sc, label)
                if f.exists() and not a.redo:
                    continue
                rec = run_one(sc, label, ctrl, loops, a.seed, a.integrator)
                atomic_write_text(f, json.dumps(to_jsonable(rec), indent=1) + "\n")
                m = rec.get("metrics", {})
                print(f"{sc} {label}: {rec['status'][:40]} vib "
                      f"{m.get('F_B_vib_rms', float('nan')):.1f} N "
                      f"({rec.get('cpu_s', 0):.0f} s cpu)", flush=True)
    print(write_table(a.out))
    if a.summary is not None:
        atomic_write_text(a.summary, json.dumps(to_jsonable(summary(load_runs(a.out))),
                                                indent=1) + "\n")
        print(f"wrote {a.summary}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
