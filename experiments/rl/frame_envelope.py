"""Four-magnet frame RL policy for the e_z / mu envelope: privileged DAgger on braking runs.

The frame policy of ``bc_finetune.py`` (case ``frame-p4``) was cloned from one fixed
washout LQR on 20 km/h windows, where the frame hardly vibrates; on braking runs it
leaves more vibration than its teacher (worst case 114 N against 77 N, docs/envs.md).
This script trains where the brake vibrates and with what a fixed gain cannot know:

1. **Episodes**: braking runs of the flexible frame (per-corner pressures), from
   43.2 km/h to standstill at a deceleration drawn from :data:`DECEL_RANGE`, friction
   level drawn among low / mean / high, pick-up welding offset e_z drawn from 0-1 mm,
   sensor noise, started at the steady state plus up to twice the harness' 0.1 mm asym2
   nudge (``init_noise`` 0.1), so the start transient and the low-speed instability are
   in every episode.
2. **Teacher** (privileged): the washout LQR designed at the plant's own e_z and mu level
   and scheduled over the speed (:class:`controllers.rl.imitation.ScheduledExpert`,
   Bryson weights, grid :data:`TEACHER_GRID`), acting on the true state.
3. **Student**: a 64-64 tanh MLP on the noisy sensors (stop forces, loop currents,
   strain gauges, accelerometers, cylinder pressures) behind the teacher's washout
   (tau 50 ms) and stacked over :data:`STACK` periods
   (:class:`controllers.rl.imitation.ObsHighpass`): the static offsets that speed, e_z
   and mu put on the sensors never reach it, so the same policy serves every operating
   point. DAgger (:func:`controllers.rl.imitation.dagger`) over :data:`ITERATIONS`.
4. **Check** on held-out braking episodes (other seeds, so other e_z, mu, deceleration
   and nudge): the vibration metric of the harness (F_B minus its centred 0.2 s mean,
   the larger of the two stop forces, RMS down to 3 km/h) of the student, the
   privileged teacher and the fixed washout LQR of ``bc_finetune.py``, with F_B,eq
   against the demand.

The harness evaluation (the frame table) is ``experiments/control/frame_table.py
--policy NAME=controllers/rl/policies/NAME/policy.json``.

Usage::

    nice python -m experiments.rl.frame_envelope --train [--ship]
    python -m experiments.rl.frame_envelope --table
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from plant.atomic_io import atomic_write_text, to_jsonable

OUT = Path("experiments/rl/out_frame_envelope")
NAME = "bc-sched-frame-p4"
"""Name of the shipped policy (behaviour-cloned from the scheduled privileged teacher)."""

DECEL_RANGE = (1.2, 2.2)
"""Decelerations (m/s^2) of the training stops (the harness' is 1.6)."""

TRAIN_KW: dict = {
    "model": "four-magnet", "actuator": "pressure-individual", "preset": "thesis-ch5-frame",
    "scenario": "braking", "braking_start_kmh": 43.2, "deceleration_range": DECEL_RANGE,
    "mu_levels": ("low", "mean", "high"), "randomize": (("e_z", 0.0, 1.0e-3),),
    "sensor_noise": 1.0, "init_noise": 0.1,
}
"""Env arguments of the training and check episodes (see the module docstring)."""

TEACHER_GRID: dict[str, tuple] = {
    "ez_grid_mm": (0.0, 0.25, 0.5, 0.75, 1.0), "mu_levels": ("low", "mean", "high"),
    "v_grid_kmh": (3, 6, 10, 15, 20, 27, 35, 44)}
"""Design grid of the privileged teacher."""

HP_TAU = 0.05
"""Washout time constant of the student's observations (s), the teacher's."""
STACK = 3
"""Periods of high-passed observations the student sees."""


@dataclass(frozen=True)
class Sizes:
    """Sizes of a training run: teacher grid, DAgger plants, periods per plant and
    iteration, iterations, and the seeds of the held-out check episodes."""

    teacher_grid: dict[str, tuple]
    n_plants: int
    periods: int
    iterations: int
    check_seeds: tuple[int, ...]


FULL = Sizes(TEACHER_GRID, 16, 2000, 6, tuple(range(5000, 5008)))
"""The run of the shipped policy."""
QUICK = Sizes({"ez_grid_mm": (0.0, 1.0), "mu_levels": ("low", "mean", "high"),
               "v_grid_kmh": (3, 20, 44)}, 2, 100, 2, (5000, 5001))
"""Sizes of ``--quick`` (a smoke run of every step, not a result)."""
V_END_KMH = 3.0
"""End of the metric window (the harness' braking scenarios stop at 3 km/h)."""


def make_batch(n: int, seeds, **extra):
    """A batched frame env with the training arguments, seeded per plant."""
    from envs.vector import BatchedTrackBrake

    b = BatchedTrackBrake(n, **{**TRAIN_KW, **extra})
    b.seed(list(seeds))
    return b


def braking_check(batch, act, reset, hp_rows: bool = False) -> list[dict]:
    """One braking episode per plant of ``batch`` with ``act(obs) -> actions``.

    ``reset(batch, obs)`` is called once after the reset. Per episode: the harness'
    vibration metric (:func:`plant.metrics.vibration` of the true stop forces, the larger
    RMS of the two, down to :data:`V_END_KMH`), its peak-to-peak, F_B,eq / demand of the
    env's contract report, the share of saturated periods, and the draws.
    """
    from plant.metrics import vibration
    from plant.units import kmh_to_ms

    s = batch.setup
    n = batch.num_envs
    obs, _ = batch.reset_all()
    reset(batch, obs)
    iA, iC = s.meas_names.index("F_B_A"), s.meas_names.index("F_B_C")
    fn = s.meas_fn
    n_max = int(batch.n_steps.max())
    F = np.full((n_max, n, 2), np.nan)
    V = np.zeros((n_max, n))
    sat = np.zeros(n)
    done = np.zeros(n, bool)
    contract: list[dict | None] = [None] * n
    draws = [dict(d) for d in batch.draws]
    iv = s.v_index
    for k in range(n_max):
        a = act(obs)
        a = np.where(done[:, None], 0.0, a)
        obs, _, term, trunc, info = batch.step(a)
        for r in np.flatnonzero(~done).tolist():
            y = np.asarray(fn(batch.X[r], s.u_nom, batch.P[r])).ravel()
            F[k, r] = y[iA], y[iC]
            V[k, r] = batch.P[r, iv]
        sat += np.where(done, 0.0, info["saturated"])
        for r in np.flatnonzero((term | trunc) & ~done).tolist():
            contract[r] = batch.contract(r)
            done[r] = True
        if done.all():
            break
    t = np.arange(n_max) * s.config.dt
    out = []
    for i in range(n):
        m = np.flatnonzero(np.isfinite(F[:, i, 0]))
        keep = m[V[m, i] >= kmh_to_ms(V_END_KMH)]
        vibs = [vibration(t[m], F[m, i, j])[:len(keep)] for j in range(2)]
        vb = max(vibs, key=lambda x: float(np.mean(x ** 2)))
        c = contract[i] or {}
        out.append({"vib_rms": float(np.sqrt(np.mean(vb ** 2))), "vib_pp": float(np.ptp(vb)),
                    "F_B_eq_ratio": c.get("F_B_eq_ratio", float("nan")),
                    "saturated_share": float(sat[i] / max(len(m), 1)),
                    "e_z_mm": 1e3 * float(draws[i].get("e_z", s.params.e_z)),
                    "mu_level": draws[i].get("mu_level"),
                    "deceleration": draws[i].get("deceleration")})
    return out


def expert_act(expert):
    """(act, reset) of :func:`braking_check` for a teacher acting on the true state."""
    holder: dict = {}

    def reset(batch, obs):
        holder["b"] = batch
        expert.start(range(batch.num_envs), batch.draws)
        expert.reset(batch.X)

    def act(obs):
        b = holder["b"]
        return expert.act(b.X, b.P[:, b.setup.v_index])

    return act, reset


def student_act(policy, dt: float):
    """(act, reset) of :func:`braking_check` for an exported student policy."""
    from controllers.rl.imitation import ObsHighpass

    holder: dict = {}

    def reset(batch, obs):
        f = ObsHighpass(batch.num_envs, batch.setup.n_obs, dt, HP_TAU, STACK,
                        batch.config.obs_clip)
        holder["f"] = f
        holder["x"] = f.reset(obs)
        holder["first"] = True

    def act(obs):
        if not holder.pop("first", False):
            holder["x"] = holder["f"].step(obs)
        return policy.forward(holder["x"])

    return act, reset


def summarise(rows: list[dict]) -> dict:
    """Mean / worst of a check."""
    v = np.array([r["vib_rms"] for r in rows])
    ratio = np.array([r["F_B_eq_ratio"] for r in rows])
    return {"vib_rms_mean": float(v.mean()), "vib_rms_worst": float(v.max()),
            "worst": rows[int(v.argmax())], "F_B_eq_ratio_min": float(np.nanmin(ratio)),
            "F_B_eq_ratio_max": float(np.nanmax(ratio)),
            "saturated_share_mean": float(np.mean([r["saturated_share"] for r in rows]))}


def train(out: Path, seed: int = 0, progress=None, quick: bool = False) -> dict:
    """Teacher design, DAgger, the exported student and the held-out check (rec.json);
    ``quick``: the sizes of :data:`QUICK`."""
    from controllers.rl.imitation import (
        LinearExpert,
        ObsHighpass,
        ScheduledExpert,
        bc_policy,
        dagger,
    )
    from controllers.rl.policy import env_metadata

    z = QUICK if quick else FULL
    grid, n_plants, periods, iterations, check_seeds = (
        z.teacher_grid, z.n_plants, z.periods, z.iterations, z.check_seeds)
    c0 = time.process_time()
    batch = make_batch(n_plants, range(seed * 1000, seed * 1000 + n_plants))
    s = batch.setup
    teacher = ScheduledExpert.design(s, grid["ez_grid_mm"], grid["mu_levels"],
                                     grid["v_grid_kmh"], tau=HP_TAU, progress=progress)
    design_cpu = time.process_time() - c0
    print(f"teacher designed ({design_cpu:.0f} cpu s)", flush=True)
    feats = ObsHighpass(n_plants, s.n_obs, s.config.dt, HP_TAU, STACK, s.config.obs_clip)
    c1 = time.process_time()
    res = dagger(batch, teacher, iterations=iterations, periods=periods, epochs=8,
                 seed=seed, features=feats,
                 progress=lambda d, t, lab: print(f"DAgger {d}/{t}: {lab}", flush=True))
    dagger_cpu = time.process_time() - c1
    meta = {**env_metadata(None, dict(TRAIN_KW)), "algo": "BC-DAgger", "name": NAME,
            "obs_stack": STACK, "obs_highpass_tau": HP_TAU,
            "teacher": teacher.design_info, "dagger": res.history}
    pol = bc_policy(res.layers, meta)
    pol.save(out / "student", "policy")
    pol.to_c_header(out / "student" / "policy.h", prefix="mtb_" + NAME.replace("-", "_"))
    # held-out check: student, privileged teacher, the fixed washout LQR
    c2 = time.process_time()
    check = {}
    fixed = LinearExpert.design(s, "pressure")
    for label, (act, reset) in (("student", student_act(pol, s.config.dt)),
                                ("teacher", expert_act(teacher)),
                                ("fixed washout LQR", expert_act(fixed))):
        b = make_batch(len(check_seeds), check_seeds)
        rows = braking_check(b, act, reset)
        check[label] = {"episodes": rows, **summarise(rows)}
        print(f"check {label}: vib mean {check[label]['vib_rms_mean']:.1f} N, worst "
              f"{check[label]['vib_rms_worst']:.1f} N, F_eq/dem "
              f"{check[label]['F_B_eq_ratio_min']:.3f}-{check[label]['F_B_eq_ratio_max']:.3f}",
              flush=True)
    rec = {"name": NAME, "train_kwargs": TRAIN_KW, "teacher": teacher.design_info,
           "student": {"hidden": [64, 64], "obs_highpass_tau": HP_TAU, "obs_stack": STACK},
           "dagger": res.history, "cpu_s": {"teacher_design": design_cpu,
                                            "dagger": dagger_cpu,
                                            "check": time.process_time() - c2},
           "check": check, "check_seeds": list(check_seeds), "quick": quick,
           "sizes": {"plants": n_plants, "periods": periods, "iterations": iterations}}
    atomic_write_text(out / "rec.json", json.dumps(to_jsonable(rec), indent=1) + "\n")
    return rec


SHIPPED = Path("controllers/rl/policies")


def ship(out: Path, dest: Path = SHIPPED) -> Path:
    """Copy the student to ``dest/NAME/`` (policy.json / .npz / .h + summary.json)."""
    from controllers.rl.export import load_policy

    rec = json.loads((out / "rec.json").read_text())
    pol = load_policy(out / "student" / "policy.json")
    d = dest / NAME
    pol.save(d, "policy")
    pol.to_c_header(d / "policy.h", prefix="mtb_" + NAME.replace("-", "_"))
    summary = {k: rec[k] for k in ("name", "train_kwargs", "teacher", "student", "dagger",
                                   "cpu_s", "check_seeds")}
    summary["what"] = ("BC-DAgger from a privileged teacher (washout LQR at the plant's own "
                       "e_z and mu, scheduled over v) on braking runs; student on "
                       "high-passed sensors")
    summary["check"] = {k: {kk: v[kk] for kk in v if kk != "episodes"}
                        for k, v in rec["check"].items()}
    atomic_write_text(d / "summary.json", json.dumps(to_jsonable(summary), indent=1) + "\n")
    return d


def table(out: Path) -> str:
    """Markdown of the held-out check (per episode and summary)."""
    rec = json.loads((out / "rec.json").read_text())
    ch = rec["check"]
    labels = list(ch)
    lines = ["| e_z mm | mu | decel m/s² | " + " | ".join(f"{lab} vib rms N" for lab in labels)
             + " |", "|---|---|---|" + "---|" * len(labels)]
    for k, ep in enumerate(ch[labels[0]]["episodes"]):
        lines.append(f"| {ep['e_z_mm']:.2f} | {ep['mu_level']} | {ep['deceleration']:.2f} | "
                     + " | ".join(f"{ch[lab]['episodes'][k]['vib_rms']:.1f}" for lab in labels)
                     + " |")
    lines.append("| **mean / worst** | | | " + " | ".join(
        f"{ch[lab]['vib_rms_mean']:.1f} / {ch[lab]['vib_rms_worst']:.1f}" for lab in labels)
        + " |")
    lines.append("| F_B,eq / demand | | | " + " | ".join(
        f"{ch[lab]['F_B_eq_ratio_min']:.3f}–{ch[lab]['F_B_eq_ratio_max']:.3f}"
        for lab in labels) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--train", action="store_true")
    ap.add_argument("--quick", action="store_true", help="smoke run (sizes of QUICK)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ship", action="store_true", help=f"copy the student to {SHIPPED}/{NAME}")
    ap.add_argument("--table", action="store_true")
    a = ap.parse_args(argv)
    if a.train:
        train(a.out, a.seed, quick=a.quick)
    if a.ship:
        print(f"shipped {ship(a.out)}")
    if a.train or a.table:
        md = table(a.out)
        atomic_write_text(a.out / "check.md", md + "\n")
        print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
