"""SAC and TD3 under the braking-force contract, from scratch and warm-started from the clone.

For each case (env id, shipped behaviour-cloned policy) and each variant

- ``td3``, ``sac``: SB3's algorithm from scratch (defaults of
  ``controllers/rl/defaults.toml``: uniform random warm-up, exploration noise 0.2 / the
  entropy tuning);
- ``td3-warm``, ``sac-warm``: started from the shipped DAgger clone of the washout LQR
  (``controllers/rl/offpolicy.py``: the clone acts during the warm-up, the actor is
  regressed onto it, the critic learns alone for ``critic_warmup`` steps, then the
  BC-regularised actor loss; exploration noise 0.02, SAC's log std starts at -4 and its
  entropy tuning at 0.01),

seeds 0, 1, 2, this script trains (:func:`controllers.rl.train.train`), records the
learning curves (return, F_B oscillation RMS and F_B mean / demand against env steps,
deterministic exported policy on the fixed seeds 1000-1004), training CPU and wall
time, and evaluates every final and best policy on **held-out** scenario seeds
(2000-2009) beside the open loop, the washout LQR (the clone's teacher, on the true
state) and the clone. ``--harness`` then runs the best off-policy policy of each case in
the evaluation harness on braking runs none of the policies was trained on, beside the
shipped clone and the washout LQR; ``--ship`` copies it into ``controllers/rl/policies``
only if it is at least as good as the shipped policy there under the contract.

Training episodes: the ``-v1`` constant-speed ids (5-25 km/h and the mu level drawn,
sensor noise) started at the steady state with a small deflection
(``start_on_limit_cycle=False``), as the clones were trained.

Usage::

    nice python -m experiments.rl.offpolicy --case single-v [--steps 20000] [--seeds 0 1 2]
    nice python -m experiments.rl.offpolicy --harness single-v
    python -m experiments.rl.offpolicy --table [--json]

Status lines go to stderr, the tables (or ``--json``) to stdout. Resumable: a
finished run (``summary.json`` + ``cpu.json``) and a stored harness run are not
repeated.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path

import numpy as np

from plant.atomic_io import atomic_savefig, atomic_write_text, to_jsonable

OUT = Path("experiments/rl/out_off")
RESULTS = Path("experiments/rl/results")
SHIPPED = Path("controllers/rl/policies")

CASES: dict[str, tuple[str, str, str]] = {
    # case: (env id, shipped policy it starts from, inputs of the teacher LQR)
    "single-v": ("mtb/SingleVoltage-v1", "bc-single-v", "voltage"),
    "double-p2": ("mtb/DoubleSeriesPressure2-v1", "bc-ppo-double-p2", "pressure"),
    "lever4-p4": ("mtb/FourLeverPressure4-v1", "bc-lever4-p4", "pressure"),
    "frame-p4": ("mtb/FramePressure4-v1", "bc-ppo-frame-p4", "pressure"),
}
"""The lever's per-loop voltages are not a case: see :func:`lever_loop_pbh`."""

TRAIN_KWARGS = {"start_on_limit_cycle": False}
WARM = {"td3": {"action_noise_std": 0.02},
        "sac": {"log_std_init": -4.0, "ent_coef": "auto_0.01"}}
"""Hyper-parameters of the warm variants on top of the defaults (the warm-start keys
themselves are the defaults: bc_weight 1, no Q filter, 2000 pre-training steps,
critic_warmup 4000, warm-up noise 0.02)."""

VARIANTS: dict[str, tuple[str, bool]] = {
    "td3": ("td3", False), "td3-warm": ("td3", True),
    "sac": ("sac", False), "sac-warm": ("sac", True),
}
EVAL_SEEDS = [1000, 1001, 1002, 1003, 1004]
"""Training-time evaluation (learning curve, best-policy selection)."""
HELDOUT_SEEDS = list(range(2000, 2010))
"""Held-out scenario seeds of the final comparison (not used in training or selection)."""

HARNESS: dict[str, tuple[str, str | None, tuple[str, ...], str]] = {
    # case: (harness model, preset, braking scenarios, washout LQR row)
    "single-v": ("single", "thesis-ch5", ("brake-mean", "brake-high"), "lqr-voltage-hp"),
    "double-p2": ("double-series", "thesis-ch5", ("brake-mean", "brake-high"),
                  "lqr-pressure-hp"),
    "lever4-p4": ("four-magnet-lever", None, ("brake-mean", "brake-high", "brake-low"),
                  "lqr-pressure-hp"),
}
"""Harness runs (43.2 -> 3 km/h at 1.6 m/s^2, 1 mrad kick, seeded sensor noise)."""


def run_dir(out: Path, case: str, variant: str, seed: int) -> Path:
    """Output directory of one training run."""
    return out / case / f"{variant}-s{seed}"


def _shipped(case: str):
    from controllers.rl.export import load_policy

    return load_policy(SHIPPED / CASES[case][1] / "policy.json")


def _progress(tag: str):
    last = [-1]

    def cb(done: int, total: int | None, label: str = "") -> None:
        pct = int(100 * done / total) if total else 0
        if pct // 20 != last[0] // 20:
            last[0] = pct
            print(f"  {tag}: {pct:3d} % {label}", file=sys.stderr, flush=True)

    return cb


def train_case(case: str, out: Path, steps: int, seeds, variants) -> list[dict]:
    """Train every run of ``case`` not yet finished; return their records."""
    from controllers.rl.train import train

    env_id = CASES[case][0]
    init = _shipped(case)
    recs = []
    for variant in variants:
        algo, warm = VARIANTS[variant]
        for seed in seeds:
            d = run_dir(out, case, variant, seed)
            if not (d / "cpu.json").exists():
                c0, t0 = time.process_time(), time.time()
                train(algo, env_id, steps, seed, d, config=WARM if warm else None,
                      env_kwargs=TRAIN_KWARGS, progress=_progress(f"{case} {variant} s{seed}"),
                      eval_every=max(1000, steps // 10), eval_seeds=EVAL_SEEDS,
                      init_policy=init if warm else None)
                atomic_write_text(d / "cpu.json", json.dumps(
                    {"cpu_s": time.process_time() - c0, "wall_s": time.time() - t0}) + "\n")
            recs.append(record(d, case, variant))
            r = recs[-1]
            print(f"{case} {variant} s{seed}: return {r['return_start']:.2f} -> "
                  f"{r['return_final']:.2f} (best {r['return_best']:.2f}), "
                  f"{r['cpu_s']:.0f} cpu s, {r['steps_per_cpu_s']:.0f} steps/cpu s",
                  file=sys.stderr, flush=True)
    return recs


def record(d: Path, case: str, variant: str) -> dict:
    """One run: learning curve, end values, times."""
    s = json.loads((d / "summary.json").read_text())
    cpu = json.loads((d / "cpu.json").read_text())
    with open(d / "learning_curve.csv") as fh:
        curve = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(fh)]
    first, last = curve[0], curve[-1]
    return {
        "case": case, "variant": variant, "algo": s["algo"], "seed": s["seed"],
        "steps": s["steps"], "cpu_s": cpu["cpu_s"], "wall_s": cpu["wall_s"],
        "train_time_s": s["train_time_s"], "steps_per_cpu_s": s["steps"] / cpu["cpu_s"],
        "return_start": first["mean_return"], "return_final": last["mean_return"],
        "return_best": s["best_return"],
        "osc_start": first["F_B_osc_rms"], "osc_final": last["F_B_osc_rms"],
        "ratio_start": first["F_B_mean"] / first["F_B_ref"],
        "ratio_final": last["F_B_mean"] / last["F_B_ref"],
        "curve": [[c["timesteps"], c["mean_return"], c["F_B_osc_rms"],
                   c["F_B_mean"] / c["F_B_ref"]] for c in curve],
        "warm_start": s.get("warm_start"), "dir": str(d),
    }


def heldout(policy, env_id: str, seeds=HELDOUT_SEEDS, expert=None) -> dict:
    """Mean return, F_B vibration RMS / demand and F_B,eq / demand over held-out seeds;
    ``policy(obs)`` or ``expert`` (a LinearExpert acting on the true state)."""
    import gymnasium as gym

    import envs  # noqa: F401

    env = gym.make(env_id, **TRAIN_KWARGS)
    rets, vib, ratio = [], [], []
    for sd in seeds:
        obs, _ = env.reset(seed=int(sd))
        if expert is not None:
            expert.reset(env.unwrapped.state[None])
        total = 0.0
        while True:
            a = (expert.act(env.unwrapped.state[None])[0] if expert is not None
                 else policy(obs))
            obs, r, term, trunc, info = env.step(np.asarray(a, np.float32))
            total += float(r)
            if term or trunc:
                break
        rets.append(total)
        vib.append(info["contract"]["F_B_vib_rms_rel"])
        ratio.append(info["contract"]["F_B_eq_ratio"])
    env.close()
    return {"return": float(np.mean(rets)), "return_std": float(np.std(rets)),
            "vib_rms_rel": float(np.mean(vib)), "F_B_eq_ratio": float(np.mean(ratio)),
            "F_B_eq_ratio_worst": float(max(ratio, key=lambda x: abs(x - 1)))}


def heldout_case(case: str, out: Path, seeds=HELDOUT_SEEDS) -> dict:
    """Held-out evaluation of the references and every finished run (``heldout.json``,
    entries reused)."""
    import gymnasium as gym

    from controllers.rl.export import load_policy
    from controllers.rl.imitation import LinearExpert
    from envs.vector import BatchedTrackBrake

    env_id, _, inputs = CASES[case]
    f = out / case / "heldout.json"
    res = json.loads(f.read_text()) if f.exists() else {}
    n_act = gym.make(env_id, **TRAIN_KWARGS).action_space.shape[0]
    if "open loop" not in res:
        res["open loop"] = heldout(lambda o: np.zeros(n_act), env_id, seeds)
    if "washout LQR" not in res:
        setup = BatchedTrackBrake(1, **{**gym.spec(env_id).kwargs, **TRAIN_KWARGS}).setup
        res["washout LQR"] = heldout(None, env_id, seeds,
                                     expert=LinearExpert.design(setup, inputs))
    if "clone" not in res:
        res["clone"] = heldout(_shipped(case).forward, env_id, seeds)
    for d in sorted((out / case).glob("*-s*/cpu.json")):
        for which in ("policy", "best_policy"):
            key = f"{d.parent.name}/{which}"
            if key not in res:
                res[key] = heldout(load_policy(d.parent / f"{which}.json").forward, env_id,
                                   seeds)
    atomic_write_text(f, json.dumps(to_jsonable(res), indent=1) + "\n")
    return res


def best_run(case: str, out: Path) -> tuple[str, dict] | None:
    """(key, held-out record) of the off-policy policy with the best *training-time*
    evaluation return (seeds 1000-1004: a run's best or final policy), so that the
    held-out seeds stay out of the selection."""
    f = out / case / "heldout.json"
    if not f.exists():
        return None
    res = json.loads(f.read_text())
    score = {}
    for r in all_records(out):
        if r["case"] != case:
            continue
        run = f"{r['variant']}-s{r['seed']}"
        score[f"{run}/best_policy"] = r["return_best"]
        score[f"{run}/policy"] = r["return_final"]
    keys = [k for k in score if k in res]
    if not keys:
        return None
    key = max(keys, key=lambda k: score[k])
    return key, {**res[key], "train_eval_return": score[key]}


def harness_case(case: str, out: Path, seed: int = 0) -> list[dict]:
    """Harness braking runs of the best off-policy policy, the shipped clone and the
    washout LQR (``<case>/harness/<scenario>__<row>.json``, resumable)."""
    from controllers.evaluation import evaluate
    from controllers.rl.policy import register_policy
    from plant.presets import preset

    model, pre, scenarios, lqr = HARNESS[case]
    best = best_run(case, out)
    if best is None:
        raise SystemExit(f"{case}: no held-out results; train and evaluate first")
    key, _ = best
    rows = {lqr: lqr,
            "clone": register_policy(f"off-{case}-clone", SHIPPED / CASES[case][1] /
                                     "policy.json"),
            key: register_policy(f"off-{case}-{key.replace('/', '-')}",
                                 out / case / f"{key}.json")}
    params = preset(pre) if pre else None
    recs = []
    for sc in scenarios:
        for label, name in rows.items():
            f = out / case / "harness" / f"{sc}__{label.replace('/', '__')}.json"
            if f.exists():
                recs.append(json.loads(f.read_text()))
                continue
            c0 = time.process_time()
            r = evaluate(name, sc, model, params, seed=seed,
                         sample_time=2e-3 if name.startswith("rl-") else 1e-3)
            rec = {"case": case, "scenario": sc, "row": label, "controller": name,
                   "metrics": dict(r.metrics), "cpu_s": time.process_time() - c0}
            atomic_write_text(f, json.dumps(to_jsonable(rec), indent=1) + "\n")
            recs.append(rec)
            m = rec["metrics"]
            print(f"{case} {sc} {label}: vib {m['F_B_vib_rms']:.1f} N, F_eq/dem "
                  f"{m['F_B_eq_ratio']:.3f}, {rec['cpu_s']:.0f} cpu s", file=sys.stderr,
                  flush=True)
    return recs


def ship_verdict(case: str, out: Path) -> dict:
    """Whether the best off-policy policy is at least as good as the shipped one under the
    contract: on every harness scenario F_B,eq within 2 % of the demand and a vibration
    RMS not above the shipped policy's, and a held-out return not below the clone's."""
    best = best_run(case, out)
    held = json.loads((out / case / "heldout.json").read_text())
    recs = [json.loads(f.read_text()) for f in sorted((out / case / "harness").glob("*.json"))]
    if best is None or not recs:
        return {"case": case, "ship": False, "why": "not evaluated"}
    key, rec = best
    why = []
    if rec["return"] < held["clone"]["return"]:
        why.append(f"held-out return {rec['return']:.3f} below the clone's "
                   f"{held['clone']['return']:.3f}")
    by = {(r["scenario"], r["row"]): r["metrics"] for r in recs}
    for sc in {r["scenario"] for r in recs}:
        m, c = by.get((sc, key)), by.get((sc, "clone"))
        if m is None or c is None:
            why.append(f"{sc}: harness run missing")
            continue
        if abs(m["F_B_eq_ratio"] - 1) > 0.02:
            why.append(f"{sc}: F_B,eq/demand {m['F_B_eq_ratio']:.3f}")
        if m["F_B_vib_rms"] > c["F_B_vib_rms"]:
            why.append(f"{sc}: vibration {m['F_B_vib_rms']:.1f} N > shipped "
                       f"{c['F_B_vib_rms']:.1f} N")
    return {"case": case, "best": key, "ship": not why, "why": why}


def ship(case: str, out: Path) -> Path | None:
    """Copy the best off-policy policy into ``controllers/rl/policies/<algo>-bc-<case>``
    if :func:`ship_verdict` allows it."""
    from controllers.rl.export import load_policy

    v = ship_verdict(case, out)
    if not v["ship"]:
        print(f"{case}: not shipped ({'; '.join(v['why'])})", file=sys.stderr)
        return None
    pol = load_policy(out / case / f"{v['best']}.json")
    algo = v["best"].split("-")[0]
    name = f"{algo}-bc-{case}"
    pol.meta = {**pol.meta, "name": name,
                "algo": f"{algo.upper()} warm-started from BC-DAgger"
                if "-warm-" in v["best"] else algo.upper()}
    d = SHIPPED / name
    pol.save(d, "policy")
    pol.to_c_header(d / "policy.h", prefix="mtb_" + name.replace("-", "_"))
    recs = [json.loads(f.read_text()) for f in sorted((out / case / "harness").glob("*.json"))]
    summary = {"name": name, "what": pol.meta["algo"], "env_id": CASES[case][0],
               "train_kwargs": TRAIN_KWARGS, "run": v["best"],
               "heldout": json.loads((out / case / "heldout.json").read_text()),
               "harness": [{"scenario": r["scenario"], "controller": r["row"],
                            **{k: r["metrics"].get(k) for k in (
                                "F_B_vib_rms", "F_B_vib_pp", "F_B_eq_ratio",
                                "stop_contact_lost_s", "saturated_s")}} for r in recs]}
    atomic_write_text(d / "summary.json", json.dumps(to_jsonable(summary), indent=1) + "\n")
    print(f"{case}: shipped {d}", file=sys.stderr)
    return d


def all_records(out: Path) -> list[dict]:
    """Records of every finished run under ``out``."""
    recs = []
    for f in sorted(out.glob("*/*-s*/cpu.json")):
        case, variant = f.parent.parent.name, f.parent.name.rsplit("-s", 1)[0]
        recs.append(record(f.parent, case, variant))
    return recs


def runs_table(recs: list[dict], out: Path) -> str:
    """Markdown: per case and variant over the seeds, learning-curve start -> end values
    and the held-out evaluation of the final policies."""
    lines = ["| case | run | steps | seeds | return start → end (per seed) | F_B osc RMS N "
             "end | F_B mean/demand end | held-out return | held-out vib/demand | "
             "held-out F_B,eq/demand | CPU s |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for case in CASES:
        f = out / case / "heldout.json"
        held = json.loads(f.read_text()) if f.exists() else {}
        for ref in ("open loop", "washout LQR", "clone"):
            if ref in held:
                h = held[ref]
                lines.append(f"| {case} | {ref} | — | — | — | — | — | {h['return']:.3f} | "
                             f"{h['vib_rms_rel']:.4f} | {h['F_B_eq_ratio']:.4f} | — |")
        for variant in VARIANTS:
            rs = [r for r in recs if r["case"] == case and r["variant"] == variant]
            if not rs:
                continue
            hs = [held.get(f"{variant}-s{r['seed']}/policy") for r in rs]
            hs = [h for h in hs if h is not None]

            def mean(xs):
                return float(np.mean(xs)) if xs else float("nan")

            ret = " / ".join(f"{r['return_start']:.2f} → {r['return_final']:.2f}" for r in rs)
            osc = " / ".join(f"{r['osc_final']:.0f}" for r in rs)
            ratio = " / ".join(f"{r['ratio_final']:.3f}" for r in rs)
            cpu = " / ".join(f"{r['cpu_s']:.0f}" for r in rs)
            lines.append(
                f"| {case} | {variant} | {rs[0]['steps']} | {len(rs)} | {ret} | {osc} | "
                f"{ratio} | {mean([h['return'] for h in hs]):.3f} | "
                f"{mean([h['vib_rms_rel'] for h in hs]):.4f} | "
                f"{mean([h['F_B_eq_ratio'] for h in hs]):.4f} | {cpu} |")
    return "\n".join(lines)


def harness_table(out: Path) -> str:
    """Markdown of every stored harness run."""
    lines = ["| case | scenario | row | F_B vib RMS N | p-p N | F_B,eq/demand | "
             "stop lost s | saturated s |", "|---|---|---|---|---|---|---|---|"]
    for f in sorted(out.glob("*/harness/*.json")):
        r = json.loads(f.read_text())
        m = r["metrics"]
        lines.append(f"| {r['case']} | {r['scenario']} | {r['row']} | "
                     f"{m['F_B_vib_rms']:.1f} | {m['F_B_vib_pp']:.0f} | "
                     f"{m['F_B_eq_ratio']:.3f} | {m.get('stop_contact_lost_s', 0):.2f} | "
                     f"{m.get('saturated_s', 0):.2f} |")
    return "\n".join(lines)


def plot_curves(recs: list[dict], case: str, path: Path) -> Path | None:
    """Learning curves of a case: return, F_B osc RMS and F_B mean / demand against env
    steps, one line per run (colour per variant), the clone's held-out level dashed."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rs = [r for r in recs if r["case"] == case]
    if not rs:
        return None
    fig = Figure(figsize=(10, 3.4), dpi=90)
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3)
    colours = dict(zip(VARIANTS, ("C0", "C1", "C2", "C3"), strict=True))
    for r in rs:
        c = np.asarray(r["curve"])
        lbl = r["variant"] if r["seed"] == min(x["seed"] for x in rs
                                               if x["variant"] == r["variant"]) else None
        for ax, col in zip(axes, (1, 2, 3), strict=True):
            ax.plot(c[:, 0], c[:, col], color=colours[r["variant"]], lw=1, label=lbl)
    axes[0].set_yscale("symlog", linthresh=1.0)
    axes[1].set_yscale("log")
    for ax, yl in zip(axes, ("return per episode (-)", "F_B osc RMS (N)",
                             "F_B mean / demand (-)"), strict=True):
        ax.set_xlabel("env steps")
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{case} ({CASES[case][0]}): SAC/TD3, 3 seeds, eval seeds 1000-1004",
                 fontsize=9)
    fig.tight_layout()
    return atomic_savefig(fig, path, overwrite=True)


def lever_loop_pbh(v_kmh: float = 20.0) -> list[dict]:
    """PBH test of the lever model's two loop voltages (both wirings) against the four
    corner pressures, at ``v_kmh`` and mean mu on the env's own actuated models: per
    oscillatory magnet mode, the input gain ``|w^H B|`` (unit-norm left eigenvector,
    unit-norm input columns) and that gain over the largest one of the same input set
    (``rel``: scale-free; ~1e-12 or less is an unreachable mode)."""
    import gymnasium as gym

    import envs
    from controllers.linear_plant import linear_plant
    from plant.units import kmh_to_ms

    rows = []
    for env_id in ("mtb/FourLeverVoltage2-v1", "mtb/FourLeverD3Voltage2-v1",
                   "mtb/FourLeverPressure4-v1"):
        kw = dict(gym.spec(env_id).kwargs)
        actuator, design = kw["actuator"], kw.get("design", "original")
        s = envs.TrackBrakeEnv(**kw).setup
        p = s.params.replace(v=kmh_to_ms(v_kmh))
        if p.friction_law == "fit":
            p = p.replace(mu_level="mean")
        lp = linear_plant(s.model, p)
        A = np.asarray(lp.sys.A)
        idx = [lp.input_names.index(n) for n in s.cmd_names]
        B = np.asarray(lp.sys.B)[:, idx]
        B = B / np.linalg.norm(B, axis=0, keepdims=True)
        import scipy.linalg as sla

        lam, W = sla.eig(A, left=True, right=False)
        mine = []
        for k in np.flatnonzero((lam.imag > 2 * np.pi * 5) & (lam.imag < 2 * np.pi * 80)):
            w = W[:, k] / np.linalg.norm(W[:, k])
            g = np.abs(w.conj() @ B)
            mine.append({"env_id": env_id, "actuator": actuator, "design": design,
                         "inputs": list(s.cmd_names), "re": float(lam[k].real),
                         "freq_hz": float(lam[k].imag / (2 * np.pi)),
                         "pbh_gain": float(np.linalg.norm(g))})
        top = max(m["pbh_gain"] for m in mine)
        rows += [{**m, "rel": m["pbh_gain"] / top} for m in
                 sorted(mine, key=lambda m: m["freq_hz"])]
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT, help="run folders")
    ap.add_argument("--results", type=Path, default=RESULTS,
                    help="where the tables, JSON and curve plots go")
    ap.add_argument("--case", action="append", default=[], choices=list(CASES))
    ap.add_argument("--variant", action="append", default=[], choices=list(VARIANTS))
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--heldout-seeds", type=int, default=len(HELDOUT_SEEDS),
                    help="number of held-out scenario seeds (2000, 2001, ...)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--harness", action="append", default=[], choices=list(HARNESS))
    ap.add_argument("--ship", action="append", default=[], choices=list(HARNESS))
    ap.add_argument("--pbh", action="store_true", help="lever loop-voltage PBH test")
    ap.add_argument("--table", action="store_true", help="only render the tables")
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    a = ap.parse_args(argv)
    if not a.table:
        for c in a.case:
            train_case(c, a.out, a.steps, a.seeds, a.variant or list(VARIANTS))
            heldout_case(c, a.out, list(range(2000, 2000 + a.heldout_seeds)))
        for c in a.harness:
            harness_case(c, a.out)
        for c in a.ship:
            ship(c, a.out)
    recs = all_records(a.out)
    data: dict = {"runs": [{k: v for k, v in r.items() if k != "curve"} for r in recs]}
    if a.pbh:
        data["lever_loop_pbh"] = lever_loop_pbh()
        atomic_write_text(a.results / "offpolicy_pbh.json",
                          json.dumps(to_jsonable(data["lever_loop_pbh"]), indent=1) + "\n")
    md = runs_table(recs, a.out)
    hm = harness_table(a.out)
    verdicts = [ship_verdict(c, a.out) for c in HARNESS
                if (a.out / c / "harness").exists()]
    data["verdicts"] = verdicts
    if recs:
        atomic_write_text(a.results / "offpolicy_runs.md", md + "\n\n" + hm + "\n")
        atomic_write_text(a.results / "offpolicy_runs.json", json.dumps(to_jsonable(
            {"runs": recs, "verdicts": verdicts}), indent=1) + "\n")
        for c in {r["case"] for r in recs}:
            plot_curves(recs, c, a.results / f"offpolicy_{c}.png")
    if a.json:
        print(json.dumps(to_jsonable(data), indent=1))
    else:
        print(md)
        print(hm)
        for v in verdicts:
            print(f"{v['case']}: {'ship' if v['ship'] else 'keep the shipped policy'} "
                  f"{v.get('best', '')} {'; '.join(v.get('why', []))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
