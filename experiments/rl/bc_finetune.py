"""BC-initialised RL under the braking-force contract: DAgger from the washout LQR, then PPO.

For each case (env id, LQR inputs):

1. the expert: the washout LQR (:class:`controllers.rl.imitation.LinearExpert`,
   Bryson weights, designed at 20 km/h, mean mu, on the env's own actuated model,
   sampled at the env's 2 ms) acting on the true state;
2. DAgger (:func:`controllers.rl.imitation.dagger`, 16 plants x 500 periods x 6
   iterations; the frame 8 x 250 x 5) into a 64-64 tanh MLP on the env's noisy *sensor*
   observations;
3. PPO fine-tuning from that actor (:func:`controllers.rl.train.train` with
   ``init_policy``; small learning rate and exploration), seeds 0, 1, 2; the best
   evaluation (the deterministic exported policy on fixed seeds) is kept, which may be
   the BC start itself (then PPO did not improve it: reported as such).

Training episodes: the ``-v1`` constant-speed ids (speed drawn from 5-25 km/h, mu level
drawn, sensor noise) started at the steady state with a small lever deflection
(``start_on_limit_cycle=False``: the controller is on from the brake application, as in
service). Starting on the *developed* limit cycle (the ids' default) asks for more than
the actuators give: the expert itself does not quench it within the 1 s episode on the
lever pressures (return -161..-196 vs -180..-199 open loop, measured).

Usage::

    nice python -m experiments.rl.bc_finetune --case lever4-p4 [--ppo-steps 20000]
    python -m experiments.rl.bc_finetune --table
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from plant.atomic_io import atomic_write_text, to_jsonable

OUT = Path("experiments/rl/out_bc")

CASES: dict[str, tuple[str, str, int, int, int]] = {
    "lever4-p4": ("mtb/FourLeverPressure4-v1", "pressure", 16, 500, 6),
    "double-p2": ("mtb/DoubleSeriesPressure2-v1", "pressure", 16, 500, 6),
    "single-v": ("mtb/SingleVoltage-v1", "voltage", 16, 500, 6),
    "frame-d3v2": ("mtb/FrameD3Voltage2-v1", "voltage", 8, 250, 5),
    "frame-p4": ("mtb/FramePressure4-v1", "pressure", 8, 250, 5),
}
"""Case -> (env id, inputs of the expert LQR, DAgger plants, periods per iteration,
iterations). The lever model's loop voltages are not a case: with either wiring two of
its four magnet modes are unreachable by the two loop voltages (PBH gain ~1e-17 at
20 km/h, mean mu: Design 3 leaves the unstable (+,-,-,+) mode at 17 Hz, Re +3.6 1/s, and
(+,-,+,-) at 42 Hz; the original wiring (+,+,-,-) at 31.5 Hz and (+,-,+,-)), so no
controller on them stabilises the lever; on the frame the loop voltages of Design 3
reach its dangerous asym2 mode."""

TRAIN_KWARGS = {"start_on_limit_cycle": False}
"""Env arguments of training on top of the registered ones (see the module docstring)."""

FINETUNE = {"ppo": {"learning_rate": 1e-5, "log_std_init": -2.3, "n_epochs": 5,
                    "clip_range": 0.1, "critic_warmup": 4096}}
"""PPO hyper-parameters of the fine-tuning (exploration std 0.1 of the action range;
the first 4096 steps fit only the critic)."""

EVAL_SEEDS = [1000, 1001, 1002, 1003, 1004, 1005]


def env_eval(policy, env_id: str, seeds=EVAL_SEEDS) -> dict:
    """Mean contract metrics of ``policy(obs)`` over ``seeds`` (training distribution)."""
    import gymnasium as gym

    import envs  # noqa: F401

    env = gym.make(env_id, **TRAIN_KWARGS)
    rets, vib, ratio = [], [], []
    for sd in seeds:
        obs, _ = env.reset(seed=int(sd))
        total = 0.0
        while True:
            obs, r, term, trunc, info = env.step(np.asarray(policy(obs), np.float32))
            total += r
            if term or trunc:
                break
        rets.append(total)
        vib.append(info["contract"]["F_B_vib_rms_rel"])
        ratio.append(info["contract"]["F_B_eq_ratio"])
    return {"mean_return": float(np.mean(rets)), "vib_rms_rel": float(np.mean(vib)),
            "F_B_eq_ratio": float(np.mean(ratio))}


def run_case(case: str, out: Path, ppo_steps: int, seeds=(0, 1, 2)) -> dict:
    """DAgger + PPO fine-tuning of one case; returns its record (also rec.json)."""
    import gymnasium as gym

    import envs  # noqa: F401
    from controllers.rl.imitation import LinearExpert, bc_policy, dagger
    from controllers.rl.policy import env_metadata
    from controllers.rl.train import train
    from envs.vector import BatchedTrackBrake

    env_id, inputs, n_plants, periods, iterations = CASES[case]
    d = out / case
    kw = {**gym.spec(env_id).kwargs, **TRAIN_KWARGS}
    c0 = time.process_time()
    batch = BatchedTrackBrake(n_plants, **kw)
    batch.seed(list(range(n_plants)))
    expert = LinearExpert.design(batch.setup, inputs)
    res = dagger(batch, expert, iterations=iterations, periods=periods, seed=0)
    bc_cpu = time.process_time() - c0
    meta = {**env_metadata(env_id, kw), "algo": "BC-DAgger",
            "teacher": {"controller": "washout LQR", **expert.design_info},
            "dagger": res.history}
    bc = bc_policy(res.layers, meta)
    bc.save(d / "bc", "policy")
    bc.to_c_header(d / "bc" / "policy.h")

    def expert_policy_eval() -> dict:
        env = gym.make(env_id, **TRAIN_KWARGS)
        rets, vib, ratio = [], [], []
        for sd in EVAL_SEEDS:
            env.reset(seed=sd)
            expert.reset(env.unwrapped.state[None])
            total = 0.0
            while True:
                a = expert.act(env.unwrapped.state[None])[0]
                _, r, term, trunc, info = env.step(a.astype(np.float32))
                total += r
                if term or trunc:
                    break
            rets.append(total)
            vib.append(info["contract"]["F_B_vib_rms_rel"])
            ratio.append(info["contract"]["F_B_eq_ratio"])
        return {"mean_return": float(np.mean(rets)), "vib_rms_rel": float(np.mean(vib)),
                "F_B_eq_ratio": float(np.mean(ratio))}

    rec: dict = {"case": case, "env_id": env_id, "train_kwargs": TRAIN_KWARGS,
                 "dagger": res.history, "bc_cpu_s": bc_cpu,
                 "open_loop": env_eval(lambda o: np.zeros(batch.setup.n_act), env_id),
                 "expert": expert_policy_eval(), "bc": env_eval(bc.forward, env_id),
                 "ppo": []}
    for seed in seeds:
        c1 = time.process_time()
        r = train("ppo", env_id, ppo_steps, seed, d / f"ppo-s{seed}", config=FINETUNE,
                  env_kwargs=TRAIN_KWARGS, eval_every=max(2048, ppo_steps // 5),
                  eval_seeds=EVAL_SEEDS, init_policy=bc)
        rows = r.evals
        rec["ppo"].append({
            "seed": seed, "steps": r.steps, "cpu_s": time.process_time() - c1,
            "train_time_s": r.train_time_s, "return_start": rows[0]["mean_return"],
            "return_final": rows[-1]["mean_return"], "return_best": r.best_return,
            "best_is_start": bool(r.best_return <= rows[0]["mean_return"]),
            "curve": [(row["timesteps"], row["mean_return"]) for row in rows],
            "best_policy": str(d / f"ppo-s{seed}" / "best_policy.json"),
        })
        print(f"{case} ppo seed {seed}: return {rows[0]['mean_return']:.2f} -> "
              f"{rows[-1]['mean_return']:.2f} (best {r.best_return:.2f}), "
              f"{rec['ppo'][-1]['cpu_s']:.0f} cpu s", flush=True)
    rec["cpu_s"] = time.process_time() - c0
    atomic_write_text(d / "rec.json", json.dumps(to_jsonable(rec), indent=1) + "\n")
    return rec


HARNESS: dict[str, tuple[str, str | None, tuple[str, ...], tuple[str, ...]]] = {
    # case: (harness model, preset (None: the harness default), scenarios, model rows)
    "lever4-p4": ("four-magnet-lever", None, ("brake-mean", "brake-high", "brake-low"),
                  ("none", "lqr-pressure-hp", "lqg-pressure")),
    "double-p2": ("double-series", "thesis-ch5", ("brake-mean", "brake-high"),
                  ("none", "lqr-pressure-hp")),
    "single-v": ("single", "thesis-ch5", ("brake-mean", "brake-high"),
                 ("none", "lqr-voltage-hp")),
}
"""Harness evaluation per case on braking scenarios (43.2 -> 3 km/h at 1.6 m/s^2, 1 mrad
kick, seeded sensor noise): the policies were trained on constant-speed windows only."""


def shipped_policy(rec: dict, out: Path) -> tuple[str, Path]:
    """(label, path) of a case's best policy: the best PPO evaluation over the seeds if
    it beats the BC start, else the BC policy itself."""
    best = max(rec["ppo"], key=lambda p: p["return_best"], default=None)
    if best is not None and not best["best_is_start"] and \
            best["return_best"] > rec["bc"]["mean_return"]:
        return f"ppo-from-bc-s{best['seed']}", Path(best["best_policy"])
    return "bc-dagger", out / rec["case"] / "bc" / "policy.json"


def evaluate_case(case: str, out: Path, seed: int = 0) -> list[dict]:
    """Harness runs of the case's shipped policy beside the model-based rows (stored as
    ``<case>/eval/<scenario>__<label>.json``, resumable)."""
    from controllers.evaluation import evaluate
    from controllers.rl.policy import register_policy
    from plant.presets import preset

    rec = json.loads((out / case / "rec.json").read_text())
    model, pre, scenarios, rows = HARNESS[case]
    label, path = shipped_policy(rec, out)
    rl_name = register_policy(f"{case}-{label}", path)
    params = preset(pre) if pre else None
    recs = []
    for sc in scenarios:
        for row in (*rows, rl_name):
            f = out / case / "eval" / f"{sc}__{row}.json"
            if f.exists():
                recs.append(json.loads(f.read_text()))
                continue
            c0 = time.process_time()
            r = evaluate(row, sc, model, params, seed=seed,
                         sample_time=2e-3 if row == rl_name else 1e-3)
            m = dict(r.metrics)
            rr = {"case": case, "scenario": sc, "controller": row, "metrics": m,
                  "baseline": dict(r.baseline), "cpu_s": time.process_time() - c0,
                  "policy": str(path) if row == rl_name else None}
            atomic_write_text(f, json.dumps(to_jsonable(rr), indent=1) + "\n")
            recs.append(rr)
            print(f"{case} {sc} {row}: vib {m['F_B_vib_rms']:.1f} N, F_eq/dem "
                  f"{m['F_B_eq_ratio']:.3f}, {rr['cpu_s']:.0f} cpu s", flush=True)
    return recs


SHIPPED = Path("controllers/rl/policies")
"""Where the shipped policies go (package data of controllers.rl)."""


def ship(case: str, out: Path, dest: Path = SHIPPED) -> Path:
    """Copy the case's shipped policy (:func:`shipped_policy`) to ``dest/<name>/`` as
    ``policy.json``/``.npz``/``.h`` with a ``summary.json`` of its training and harness
    results; the name says what it is (``bc-`` DAgger, ``bc-ppo-`` PPO from BC)."""
    from controllers.rl.export import load_policy

    rec = json.loads((out / case / "rec.json").read_text())
    label, path = shipped_policy(rec, out)
    pol = load_policy(path)
    name = f"{'bc' if label == 'bc-dagger' else 'bc-ppo'}-{case}"
    pol.meta = {**pol.meta, "name": name,
                "algo": "BC-DAgger" if label == "bc-dagger" else "PPO from BC-DAgger"}
    d = dest / name
    pol.save(d, "policy")
    pol.to_c_header(d / "policy.h", prefix="mtb_" + name.replace("-", "_"))
    evals = [json.loads(f.read_text()) for f in sorted((out / case / "eval").glob("*.json"))]
    summary = {
        "name": name, "what": pol.meta["algo"], "env_id": rec["env_id"],
        "train_kwargs": rec["train_kwargs"], "teacher": pol.meta.get("teacher"),
        "dagger": rec["dagger"], "bc_cpu_s": rec["bc_cpu_s"],
        "env_eval": {k: rec[k] for k in ("open_loop", "expert", "bc")},
        "ppo_finetune": [{k: p[k] for k in ("seed", "steps", "cpu_s", "return_start",
                                            "return_final", "return_best")}
                         for p in rec["ppo"]],
        "harness": [{"scenario": e["scenario"], "controller": e["controller"],
                     **{k: e["metrics"].get(k) for k in (
                         "F_B_vib_rms", "F_B_vib_pp", "F_B_eq_ratio", "stop_contact_lost_s",
                         "saturated_s", "closed_loop_max_re")}} for e in evals],
    }
    atomic_write_text(d / "summary.json", json.dumps(to_jsonable(summary), indent=1) + "\n")
    return d


def eval_table(out: Path) -> str:
    """Markdown of every stored harness run."""
    lines = ["| case | scenario | controller | F_B vib RMS N | p-p N | F_B,eq/demand | "
             "stop lost s | effort du/dp rms | saturated s | max Re 1/s |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for f in sorted(out.glob("*/eval/*.json")):
        r = json.loads(f.read_text())
        m = r["metrics"]
        lines.append(
            f"| {r['case']} | {r['scenario']} | {r['controller']} | {m['F_B_vib_rms']:.1f} | "
            f"{m['F_B_vib_pp']:.0f} | {m['F_B_eq_ratio']:.3f} | "
            f"{m.get('stop_contact_lost_s', float('nan')):.2f} | "
            f"{m.get('du_rms', float('nan')):.1f} V / "
            f"{m.get('dp_rms_bar', float('nan')):.2f} bar | "
            f"{m.get('saturated_s', float('nan')):.2f} | "
            f"{m.get('closed_loop_max_re', float('nan')):.2f} |")
    return "\n".join(lines)


def table(out: Path) -> str:
    """Markdown: env-level results and learning-curve end values per case."""
    lines = ["| case | open loop return (vib) | expert | BC (DAgger) | PPO from BC, "
             "seeds: start -> final (best) | cpu s (BC + PPO) |", "|---|---|---|---|---|---|"]
    for f in sorted(out.glob("*/rec.json")):
        r = json.loads(f.read_text())

        def cell(e):
            return f"{e['mean_return']:.2f} ({e['vib_rms_rel']:.3f}, {e['F_B_eq_ratio']:.3f})"

        ppo = "; ".join(f"{p['return_start']:.2f} → {p['return_final']:.2f} "
                        f"({p['return_best']:.2f})" for p in r["ppo"])
        lines.append(f"| {r['case']} | {cell(r['open_loop'])} | {cell(r['expert'])} | "
                     f"{cell(r['bc'])} | {ppo} | {r['bc_cpu_s']:.0f} + "
                     f"{sum(p['cpu_s'] for p in r['ppo']):.0f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--case", action="append", default=[], choices=list(CASES))
    ap.add_argument("--ppo-steps", type=int, default=20_000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--table", action="store_true")
    ap.add_argument("--evaluate", action="append", default=[], choices=list(HARNESS),
                    help="harness runs of this case's shipped policy (after training)")
    ap.add_argument("--ship", action="append", default=[], choices=list(CASES),
                    help="copy this case's policy into controllers/rl/policies/")
    a = ap.parse_args(argv)
    for c in a.case:
        run_case(c, a.out, a.ppo_steps, tuple(a.seeds))
    for c in a.evaluate:
        evaluate_case(c, a.out)
    for c in a.ship:
        print(f"shipped {ship(c, a.out)}")
    md = table(a.out)
    atomic_write_text(a.out / "runs.md", md + "\n")
    print(md)
    ev = eval_table(a.out)
    atomic_write_text(a.out / "eval.md", ev + "\n")
    print(ev)
    return 0


if __name__ == "__main__":
    sys.exit(main())
