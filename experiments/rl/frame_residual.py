"""Residual RL around the fixed washout LQR on the four-magnet frame (e_z / mu envelope).

The policy (:class:`controllers.rl.residual.ResidualLQR`) is the harness' washout LQR on
the four corner pressures (``lqr-pressure-hp``: designed at 20 km/h, mean mu,
e_z = 0.47 mm, discrete at 1 ms, full state measured with noise, 50 ms washout) plus a
residual that is zero at the start of training. It sees the same information as that
LQR (every state, with the harness' sensor noise) and the vehicle speed (speed sensor
``v_vcl``, 0.05 m/s noise), at the LQR's sample time (1 ms).

Training: augmented random search (ARS, Mania et al. 2018: antithetic perturbations of
the policy parameters, update along the reward differences scaled by their standard
deviation) on the true objective. Each iteration draws ``episodes`` short episodes and
runs every perturbation pair on the *same* episodes (common random numbers: the same
plant, start, deceleration and noise), all rows in one batched frame step:

- **Episodes** (where the vibration RMS lives): the start transient after a random
  asym2 nudge (0-0.2 mm, either sign), started at the steady state of a plant drawn
  from the pool (e_z 0-1 mm, mu low / mean / high) at 43.2 or 30 km/h, and the
  low-speed window (starts at 18 and 11 km/h), each braking at a deceleration drawn
  from 1.2-2.2 m/s^2 for :data:`EPISODE_S`, with the harness' sensor noise.
- **Reward**: minus the mean over the episodes of log J, J the mean square of the
  vibration part (F_B minus its centred 0.2 s mean, :func:`plant.metrics.vibration`)
  of the two stop forces. No term on the mean force: the residual keeps the static
  command nominal at every steady state (controllers/rl/residual.py), and the
  contract is checked on the held-out runs.

Checkpoints are compared on **held-out** full braking runs (43.2 -> 3 km/h, other
seeds: plants off the pool grid, other decelerations and nudges), the policy against the
washout LQR on the same runs; the harness table (``experiments/control/frame_table.py
--scenarios all --policy NAME=controllers/rl/policies/NAME/policy.json``) is the test
set, never used for training or selection.

Usage::

    nice python -m experiments.rl.frame_residual --train [--iterations 50] [--ship]
    python -m experiments.rl.frame_residual --table

The shipped run's record (learning curve, checkpoints, held-out runs, CPU times) is
``experiments/rl/results/frame_residual_run.json`` / ``frame_residual_heldout.md``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from plant.atomic_io import atomic_write_text, to_jsonable

OUT = Path("experiments/rl/out_frame_residual")
NAME = "res-lqr-frame-p4"
"""Name of the shipped policy."""
SHIPPED = Path("controllers/rl/policies")

ENV_KW: dict = {"model": "four-magnet", "actuator": "pressure-individual",
                "preset": "thesis-ch5-frame", "scenario": "braking",
                "braking_start_kmh": 43.2, "dt": 1e-3}
"""The frame env whose setup (model, compiled step, commands) the rollouts use."""

POOL_EZ_MM = (0.0, 0.25, 0.5, 0.75, 1.0)
POOL_MU = ("low", "mean", "high")
POOL_V_KMH = (43.2, 30.0, 18.0, 11.0)
"""Start plants of the training episodes: e_z x mu level x start speed."""
DECEL_RANGE = (1.2, 2.2)
NUDGE_MAX = 2.0
"""Largest nudge, in units of the harness' 0.1 mm asym2 nudge (either sign)."""
EPISODE_S = 0.3
"""Length of a training episode (s): the start transient holds most of the RMS."""
V_END_KMH = 3.0
GRID_EZ_MM = (0.0, 0.25, 0.5, 0.75, 1.0)
GRID_V_KMH = (5, 10, 15, 20, 25, 30, 35, 40, 45)
RE_BOUND = -0.5
"""Safety layer of the training: an update is accepted only if the closed loop,
linearised at frozen speed on every point of the grid (e_z x mu level x speed), keeps
max Re(lambda) <= max(RE_BOUND, the washout LQR's own max) (1/s); otherwise the step
is halved (up to 4 times) or dropped."""
V_DESIGN_KMH = 20.0
V_SCALE_KMH = 20.0


@dataclass(frozen=True)
class Start:
    """A start plant: env state, parameters, and its draw labels."""

    x: np.ndarray
    p: np.ndarray
    e_z_mm: float
    mu_level: str
    v_kmh: float


def policy_controlled(policy, model) -> list[int]:
    """Indices of the policy's commands among the model's inputs."""
    return [list(model.input_names).index(c) for c in policy.commands]


class StabilityGrid:
    """Frozen-speed linearisations of the harness model on the envelope grid, for the
    closed-loop max Re of a residual policy (:meth:`max_re`)."""

    def __init__(self, policy, progress=print) -> None:
        from controllers.catalogue import default_params, design_controller
        from controllers.scheduling import plants_along_speed

        base = default_params("four-magnet")
        _, lp, model = design_controller("lqr-pressure-hp", "four-magnet", base,
                                         "frame-brake-ez045", 1e-3)
        self.model, self.u_op = model, dict(zip(model.input_names, np.asarray(lp.op.u)))
        self.points, self.plants = [], []
        c0 = time.process_time()
        for ez in GRID_EZ_MM:
            for lvl in POOL_MU:
                for vk, lpk in plants_along_speed(model, base.replace(e_z=ez * 1e-3),
                                                  GRID_V_KMH, lvl):
                    self.points.append((ez, lvl, vk))
                    self.plants.append(lpk)
        from controllers.closed_loop import discretize

        self._disc = []
        for lpk in self.plants:
            A, B, C = (np.asarray(m) for m in (lpk.sys.A, lpk.sys.B, lpk.sys.C))
            Ad, Bd = discretize(A, B, 1e-3)
            self._disc.append((Ad, Bd[:, list(policy_controlled(policy, model))],
                               C[[lpk.output_names.index(m) for m in policy.state_names]]))
        progress(f"stability grid: {len(self.plants)} plants linearised "
                 f"({time.process_time() - c0:.0f} cpu s)")
        self.policy = policy

    def re(self, theta) -> np.ndarray:
        """Closed-loop max Re (1/s) at every grid point for coefficients ``theta``: the
        closed-loop matrix of :func:`controllers.closed_loop.closed_loop_matrix` (plant
        discretised with a zero-order hold of 1 ms once per point)."""
        from controllers.rl.residual import ResidualController

        rc = ResidualController(self.policy.with_theta(theta), self.model.input_names,
                                self.u_op)
        out = np.empty(len(self.plants))
        for k, (lp, (Ad, Bu, Cy)) in enumerate(zip(self.plants, self._disc, strict=True)):
            Ac, Bc, Cc, Dc, _, _ = rc.lti_at(float(lp.params.v))
            n = Ad.shape[0]
            Acl = np.empty((n + Ac.shape[0],) * 2)
            Acl[:n, :n] = Ad + Bu @ Dc @ Cy
            Acl[:n, n:] = Bu @ Cc
            Acl[n:, :n] = Bc @ Cy
            Acl[n:, n:] = Ac
            z = np.linalg.eigvals(Acl).astype(complex)
            out[k] = float((np.log(z) / 1e-3).real.max())
        return out

    def max_re(self, theta) -> tuple[float, tuple]:
        r = self.re(theta)
        k = int(np.argmax(r))
        return float(r[k]), self.points[k]


class FrameRollout:
    """Batched closed-loop rollouts of the frame under a residual policy.

    Uses the frame env's setup (the one model, its implicit trapezoidal step at
    h = 0.1 ms, the command scaling) and drives it directly: measurements are the
    harness' (every state plus the speed, with :func:`plant.sensors.default_noise`
    noise), so training sees what the harness controller sees.
    """

    def __init__(self, policy, setup) -> None:
        from plant.sensors import default_noise

        self.policy = policy
        self.setup = s = setup
        env_states = list(s.model.state_names)
        self.map: list[int | None] = []  # per policy state: env index, or None (u_conv)
        for n in policy.state_names:
            if n in env_states:
                self.map.append(env_states.index(n))
            elif n == "u_conv":
                self.map.append(None)
            else:
                raise ValueError(f"policy state {n!r} is not in the env model")
        self.env_idx = np.array([-1 if m is None else m for m in self.map])
        self.const = np.array([s.params.u_src if m is None else 0.0 for m in self.map])
        self.noise = np.array([default_noise(n) for n in policy.measurements])
        self.iv = s.v_index
        self.out = s.model.output_fn(("F_B_A", "F_B_C"))
        self._maps: dict[int, Any] = {}

    def measure(self, X: np.ndarray, v: np.ndarray, rng: np.random.Generator,
                period: int | None = None) -> np.ndarray:
        """The measurements (states, speed) with sensor noise; row r gets the noise of
        row ``r % period`` (common random numbers across the copies of an episode)."""
        Y = np.where(self.env_idx >= 0, X[:, np.maximum(self.env_idx, 0)], self.const)
        Y = np.column_stack([Y, v])
        n = len(Y) if period is None else int(period)
        z = rng.standard_normal((n, Y.shape[1]))
        return Y + self.noise * z[np.arange(len(Y)) % n]

    def forces(self, X: np.ndarray, U: np.ndarray, P: np.ndarray) -> np.ndarray:
        n = X.shape[0]
        f = self._maps.get(n)
        if f is None:
            f = self._maps[n] = self.out.map(n)
        return np.asarray(f(X.T, U.T, P.T)).T

    def run(self, X0: np.ndarray, P0: np.ndarray, decel: np.ndarray, n_steps: int,
            theta=None, seed: int = 0, v_end: float = 0.0, period: int | None = None):
        """Closed-loop run of every row for ``n_steps`` periods (or until its speed
        falls below ``v_end``); returns the stop forces (n_steps, N, 2) (NaN after a
        row's end), the speeds and the saturated periods per row. ``period``: rows
        ``r`` and ``r + period`` get the same sensor noise."""
        from controllers.rl.residual import ResidualRunner

        s = self.setup
        dt = s.config.dt
        X, P = X0.copy(), P0.copy()
        n = len(X)
        stepper = s.make_stepper()
        run = ResidualRunner(self.policy, n)
        rng = np.random.default_rng(seed)
        F = np.full((n_steps, n, 2), np.nan)
        V = np.full((n_steps, n), np.nan)
        sat = np.zeros(n)
        v0 = P0[:, self.iv].copy()
        for k in range(n_steps):
            v = np.maximum(v0 - decel * dt * k, 0.0)
            live = v >= v_end
            if not live.any():
                break
            P[:, self.iv] = v
            du = run.step(self.measure(X, v, rng, period), theta)
            a = du / s.cmd_span_v
            sat += live * np.any(np.abs(a) >= 1.0, axis=1)
            U = s.command_inputs(a)
            F[k] = np.where(live[:, None], self.forces(X, U, P), np.nan)
            V[k] = np.where(live, v, np.nan)
            X = s.frame_advance(stepper, X, U, P)
        return F, V, sat


def vib_ms(F: np.ndarray, dt: float, worst: bool = False) -> np.ndarray:
    """Mean square of the vibration part per row ((n, N, 2) forces, NaN-padded): the
    mean of the two stop forces, or the larger (``worst``, the harness metric)."""
    from plant.metrics import vibration

    out = np.empty(F.shape[1])
    for i in range(F.shape[1]):
        m = np.flatnonzero(np.isfinite(F[:, i, 0]))
        t = m * dt
        ms = [float(np.mean(vibration(t, F[m, i, j]) ** 2)) for j in range(2)]
        out[i] = max(ms) if worst else 0.5 * sum(ms)
    return out


def base_policy(progress=print):
    """The zero residual around the harness' ``lqr-pressure-hp`` (designed as the
    frame table does: 20 km/h, mean mu, e_z = 0.47 mm, 1 ms), with the state groups
    classified from steady states at three operating points."""
    from controllers.catalogue import default_params, design_controller
    from controllers.evaluation import _run_plant
    from controllers.rl.residual import GROUPS, ResidualLQR, classify_states
    from plant.units import kmh_to_ms

    base = default_params("four-magnet")
    ctrl, lp, model = design_controller("lqr-pressure-hp", "four-magnet", base,
                                        "frame-brake-ez045", 1e-3)
    inner = ctrl.controller
    names = list(model.input_names)
    ctl = list(inner.controlled)
    cmds = [names[i] for i in ctl]
    ops = []
    for ez, lvl, v in ((0.2e-3, "low", 43.2), (1.0e-3, "high", 11.0), (0.6e-3, "mean", 25.0)):
        ops.append(_run_plant(model, base.replace(e_z=ez, mu_level=lvl,
                                                  v=kmh_to_ms(v))).op.x)
    u_op = np.asarray(lp.op.u, float)
    group, x_ref = classify_states(model.state_names, np.array(ops), float(u_op[ctl[0]]))
    if not np.allclose(inner.x_op, [lp.op.outputs[n] for n in inner.measurements]):
        raise RuntimeError("washout operating point differs from the LQR's")
    z = np.zeros(len(GROUPS))
    pol = ResidualLQR(NAME, tuple(inner.measurements), inner.K[:len(ctl)], group, x_ref,
                      ctrl.a, z, z, z, z, kmh_to_ms(V_DESIGN_KMH), kmh_to_ms(V_SCALE_KMH),
                      tuple(cmds), u_op[ctl], tuple(names), u_op, 1e-3,
                      meta={"base": {"controller": "lqr-pressure-hp", "design_point":
                                     "20 km/h, mean mu, e_z 0.47 mm", "tau_s": ctrl.tau,
                                     "sample_time_s": 1e-3, "design": dict(
                                         inner.design_info) if hasattr(
                                         inner, "design_info") else {}},
                            "groups": {g: int(np.sum(group == k))
                                       for k, g in enumerate(GROUPS)}})
    progress(f"base: lqr-pressure-hp K {inner.K.shape}, groups {pol.meta['groups']}")
    return pol


def _continue_speed(setup, x: np.ndarray, p: np.ndarray, v_from: float, v_to: float
                    ) -> np.ndarray:
    """Steady state at ``v_to`` (km/h) continued from the one ``x`` at ``v_from`` in
    steps of at most 5 km/h (as the harness continues its runs from 20 km/h)."""
    from plant.units import kmh_to_ms

    q = p.copy()
    for v in np.linspace(v_from, v_to, 1 + int(np.ceil(abs(v_to - v_from) / 5)))[1:]:
        q[setup.v_index] = kmh_to_ms(float(v))
        x, ok = setup.steady_solve(x, q)
        if not ok:
            raise RuntimeError(f"no steady state at {v:.1f} km/h")
    return x


def steady20(setup, ez_mm: float, lvl: str) -> tuple[np.ndarray, np.ndarray]:
    """Steady state and parameter vector at 20 km/h for e_z (mm) and a friction level,
    solved as the harness and the env do (20 km/h: friction selects the outward-endpiece
    contact branch)."""
    from plant.friction import MU_FIT_LEVELS
    from plant.operating_point import find_steady_state
    from plant.symbolic import PARAM_NAMES, pack_params
    from plant.units import kmh_to_ms

    par = setup.params.replace(e_z=ez_mm * 1e-3, mu_level=lvl, v=kmh_to_ms(V_DESIGN_KMH))
    p = pack_params(par)
    p[list(PARAM_NAMES).index("mu_k_level")] = MU_FIT_LEVELS[lvl].k_level
    op = find_steady_state(setup.model, par, u=setup.u_nom)
    return np.asarray(op.x, float), p


def make_pool(setup, progress=print) -> list[Start]:
    """Steady states of the pool plants: per friction level along e_z at 20 km/h, then
    continued in the speed to each start speed."""
    from plant.units import kmh_to_ms

    out = []
    for lvl in POOL_MU:
        for ez in POOL_EZ_MM:
            x, p = steady20(setup, ez, lvl)
            for v in POOL_V_KMH:
                xs = _continue_speed(setup, x, p, V_DESIGN_KMH, v)
                q = p.copy()
                q[setup.v_index] = kmh_to_ms(v)
                out.append(Start(xs, q, ez, lvl, v))
        progress(f"pool: {lvl} mu done ({len(out)} plants)")
    return out


def draw_episodes(pool: list[Start], n: int, rng: np.random.Generator):
    """``n`` training episodes: start plant, signed nudge factor, deceleration."""
    k = rng.integers(len(pool), size=n)
    nudge = rng.uniform(-NUDGE_MAX, NUDGE_MAX, size=n)
    decel = rng.uniform(*DECEL_RANGE, size=n)
    return k, nudge, decel


def _theta_rows(theta: dict, deltas: np.ndarray, mask: np.ndarray, nu: float,
                reps: int) -> dict:
    """Per-row coefficients: for each direction +nu*delta and -nu*delta, each
    repeated ``reps`` times (one per episode)."""
    flat = np.concatenate([theta[k] for k in ("alpha", "beta", "gamma", "delta")])
    rows = []
    for d in deltas:
        for sgn in (1.0, -1.0):
            rows += [flat + sgn * nu * d * mask] * reps
    R = np.array(rows)
    g = len(theta["alpha"])
    return {k: R[:, j * g:(j + 1) * g] for j, k in enumerate(("alpha", "beta", "gamma",
                                                              "delta"))}


def trainable_mask():
    from controllers.rl.residual import B_GROUPS, C_GROUPS, GROUPS

    b = np.array([g in B_GROUPS for g in GROUPS], float)
    c = np.array([g in C_GROUPS for g in GROUPS], float)
    return np.concatenate([b, b, c, c])


def heldout(roll: FrameRollout, setup, thetas: dict[str, dict], seeds, progress=print):
    """Full braking runs 43.2 -> 3 km/h on held-out plants (e_z, mu, deceleration and
    nudge drawn from each seed), every policy on the same runs (same noise)."""
    from plant.units import kmh_to_ms

    eps = []
    for sd in seeds:
        r = np.random.default_rng(int(sd))
        ez = float(r.uniform(0.0, 1.0))
        lvl = POOL_MU[int(r.integers(3))]
        decel = float(r.uniform(*DECEL_RANGE))
        nudge = float(r.uniform(0.5, NUDGE_MAX)) * (1 if r.random() < 0.5 else -1)
        x, p = steady20(setup, ez, lvl)
        x = _continue_speed(setup, x, p, V_DESIGN_KMH, 43.2)
        p[setup.v_index] = kmh_to_ms(43.2)
        eps.append({"seed": int(sd), "e_z_mm": ez, "mu_level": lvl, "decel": decel,
                    "nudge": nudge, "x": x + nudge * setup.nudge, "p": p})
    labels = list(thetas)
    n_e = len(eps)
    X0 = np.array([e["x"] for e in eps] * len(labels))
    P0 = np.array([e["p"] for e in eps] * len(labels))
    dec = np.array([e["decel"] for e in eps] * len(labels))
    th = {k: np.concatenate([np.tile(thetas[lab][k], (n_e, 1)) for lab in labels])
          for k in ("alpha", "beta", "gamma", "delta")}
    dt = setup.config.dt
    n_steps = int(np.ceil((kmh_to_ms(43.2) - kmh_to_ms(V_END_KMH)) / min(dec) / dt)) + 1
    c0 = time.process_time()
    # the same noise for every policy: rows of one episode share the rng stream position
    F, _, sat = roll.run(X0, P0, dec, n_steps, th, seed=int(seeds[0]),
                         v_end=kmh_to_ms(V_END_KMH), period=n_e)
    rms = np.sqrt(vib_ms(F, dt, worst=True))
    out = {}
    for j, lab in enumerate(labels):
        rows = []
        for i, e in enumerate(eps):
            row = j * n_e + i
            rows.append({k: e[k] for k in ("seed", "e_z_mm", "mu_level", "decel", "nudge")}
                        | {"vib_rms": float(rms[row]),
                           "saturated_s": float(sat[row] * dt)})
        v = np.array([r["vib_rms"] for r in rows])
        out[lab] = {"episodes": rows, "vib_rms_mean": float(v.mean()),
                    "vib_rms_worst": float(v.max())}
    progress(f"held-out check: {n_e} runs x {len(labels)} policies, "
             f"{time.process_time() - c0:.0f} cpu s: " + ", ".join(
                 f"{lab} mean {out[lab]['vib_rms_mean']:.1f} worst "
                 f"{out[lab]['vib_rms_worst']:.1f} N" for lab in labels))
    return out


def train(out: Path, iterations: int = 50, directions: int = 8, episodes: int = 4,
          nu: float = 0.1, lr: float = 0.1, seed: int = 0, check_every: int = 10,
          heldout_seeds=tuple(range(7000, 7008)), progress=print) -> dict:
    """ARS on the residual coefficients; learning curve, checkpoints, held-out check."""
    from envs.config import EnvConfig, plant_setup

    c0 = time.process_time()
    pol0 = base_policy(progress)
    setup = plant_setup(EnvConfig.from_kwargs(ENV_KW))
    pool = make_pool(setup, progress)
    roll = FrameRollout(pol0, setup)
    grid = StabilityGrid(pol0, progress)
    re0, pt0 = grid.max_re(pol0.theta)
    bound = max(RE_BOUND, re0)
    progress(f"washout LQR: closed-loop max Re {re0:.2f} 1/s on the grid (at {pt0}); "
             f"bound {bound:.2f}")
    setup_cpu = time.process_time() - c0
    progress(f"setup {setup_cpu:.0f} cpu s")
    rng = np.random.default_rng(seed)
    mask = trainable_mask()
    theta = pol0.theta
    dt = setup.config.dt
    n_steps = round(EPISODE_S / dt)
    # a fixed validation set of short episodes (base LQR's J once)
    vk, vn, vd = draw_episodes(pool, 24, np.random.default_rng(seed + 999))
    VX = np.array([pool[k].x + a * setup.nudge for k, a in zip(vk, vn)])
    VP = np.array([pool[k].p for k in vk])
    F, _, _ = roll.run(VX, VP, vd, n_steps, None, seed=seed + 999)
    J_val0 = vib_ms(F, dt)
    curve: list[dict[str, Any]] = []
    checkpoints: dict[int, dict[str, Any]] = {}
    c1 = time.process_time()
    for it in range(iterations + 1):
        if it % check_every == 0 or it == iterations:
            th_rows = {k: np.tile(v, (len(vk), 1)) for k, v in theta.items()}
            F, _, _ = roll.run(VX, VP, vd, n_steps, th_rows, seed=seed + 999)
            ratio = float(np.exp(np.mean(np.log(vib_ms(F, dt) / J_val0))))
            checkpoints[it] = {"theta": {k: v.tolist() for k, v in theta.items()},
                               "val_ms_ratio": ratio, "max_re": grid.max_re(theta)[0]}
            progress(f"iter {it}: validation mean-square ratio to the LQR {ratio:.4f}")
        if it == iterations:
            break
        ek, en, ed = draw_episodes(pool, episodes, rng)
        deltas = rng.standard_normal((directions, mask.size))
        th = _theta_rows(theta, deltas, mask, nu, episodes)
        reps = 2 * directions
        X0 = np.array([pool[k].x + a * setup.nudge for k, a in zip(ek, en)] * reps)
        P0 = np.array([pool[k].p for k in ek] * reps)
        dec = np.tile(ed, reps)
        F, _, _ = roll.run(X0, P0, dec, n_steps, th, seed=seed * 100003 + it,
                           period=episodes)
        R = -np.log(vib_ms(F, dt)).reshape(directions, 2, episodes).mean(axis=2)
        diff = R[:, 0] - R[:, 1]
        sig = float(np.std(R)) or 1.0
        step = lr / (directions * sig) * (diff[:, None] * deltas).sum(axis=0) * mask
        flat0 = np.concatenate([theta[k] for k in ("alpha", "beta", "gamma", "delta")])
        g = len(theta["alpha"])
        accepted, re_new = False, float("nan")
        for _ in range(5):  # the safety layer: halve a step that loses stability margin
            flat = flat0 + step
            cand = {k: flat[j * g:(j + 1) * g] for j, k in enumerate(("alpha", "beta",
                                                                      "gamma", "delta"))}
            re_new, _pt = grid.max_re(cand)
            if re_new <= bound:
                theta, accepted = cand, True
                break
            step = 0.5 * step
        curve.append({"iteration": it + 1, "reward_mean": float(R.mean()),
                      "reward_sd": sig, "step_norm": float(np.linalg.norm(step)),
                      "accepted": accepted, "max_re": re_new})
        progress(f"iter {it + 1}: reward {R.mean():.3f} (sd {sig:.3f}), "
                 f"|step| {np.linalg.norm(step):.3f}{'' if accepted else ' rejected'}, "
                 f"max Re {re_new:.2f}, {time.process_time() - c1:.0f} cpu s")
    train_cpu = time.process_time() - c1
    # held-out: the LQR, the final policy and the best validation checkpoint
    best_it = min(checkpoints, key=lambda i: checkpoints[i]["val_ms_ratio"])
    cand = {"lqr-pressure-hp": pol0.theta,
            f"final (iter {iterations})": theta}
    if best_it not in (0, iterations):
        cand[f"checkpoint {best_it}"] = {k: np.asarray(v) for k, v in
                                         checkpoints[best_it]["theta"].items()}
    c2 = time.process_time()
    check = heldout(roll, setup, cand, heldout_seeds, progress)
    check_cpu = time.process_time() - c2
    rec = {"name": NAME, "env_kwargs": ENV_KW, "pool": {"e_z_mm": POOL_EZ_MM, "mu": POOL_MU,
                                                        "v_kmh": POOL_V_KMH},
           "episode_s": EPISODE_S, "decel_range": DECEL_RANGE, "nudge_max": NUDGE_MAX,
           "ars": {"iterations": iterations, "directions": directions,
                   "episodes": episodes, "nu": nu, "lr": lr, "seed": seed},
           "curve": curve, "checkpoints": checkpoints, "heldout_seeds": list(heldout_seeds),
           "heldout": check, "re_bound": bound, "lqr_max_re": re0,
           "cpu_s": {"setup": setup_cpu, "train": train_cpu,
                                       "heldout": check_cpu},
           "base": pol0.to_dict()}
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "rec.json", json.dumps(to_jsonable(rec), indent=1) + "\n")
    return rec


def select(rec: dict) -> tuple[str, dict]:
    """The shipped candidate: the lowest held-out worst case among the trained ones
    (held-out runs only; the LQR is the reference)."""
    ho = rec["heldout"]
    labels = [k for k in ho if k != "lqr-pressure-hp"]
    lab = min(labels, key=lambda k: (ho[k]["vib_rms_worst"], ho[k]["vib_rms_mean"]))
    if lab.startswith("final"):
        it = rec["ars"]["iterations"]
    else:
        it = int(lab.split()[-1])
    return lab, rec["checkpoints"][str(it)]["theta"] if str(it) in rec["checkpoints"] \
        else rec["checkpoints"][it]["theta"]


def ship(out: Path, dest: Path = SHIPPED) -> Path:
    """Write the selected policy to ``dest/NAME/`` (policy.json / .mat / .h,
    summary.json)."""
    from controllers.rl.residual import ResidualLQR

    rec = json.loads((out / "rec.json").read_text())
    lab, theta = select(rec)
    base = ResidualLQR.from_dict(rec["base"])
    meta = {"algo": "ARS (residual around lqr-pressure-hp)", "selected": lab,
            "information": "full state (harness sensor noise) + speed sensor v_vcl",
            "training": {k: rec[k] for k in ("ars", "pool", "episode_s", "decel_range",
                                             "nudge_max", "cpu_s")}}
    pol = base.with_theta(theta, NAME, meta)
    d = dest / NAME
    pol.save(d, "policy")
    summary = {"name": NAME, "selected": lab, "theta": theta,
               "heldout": {k: {kk: v[kk] for kk in ("vib_rms_mean", "vib_rms_worst")}
                           for k, v in rec["heldout"].items()},
               "curve_end": rec["curve"][-3:], "cpu_s": rec["cpu_s"]}
    atomic_write_text(d / "summary.json", json.dumps(to_jsonable(summary), indent=1) + "\n")
    return d


def table(out: Path) -> str:
    """Markdown of the held-out check (per run and summary)."""
    rec = json.loads((out / "rec.json").read_text())
    ho = rec["heldout"]
    labels = list(ho)
    lines = ["| e_z mm | mu | decel m/s² | nudge × 0.1 mm | " + " | ".join(
        f"{lab} vib rms N" for lab in labels) + " |",
        "|---|---|---|---|" + "---|" * len(labels)]
    for k, ep in enumerate(ho[labels[0]]["episodes"]):
        lines.append(f"| {ep['e_z_mm']:.2f} | {ep['mu_level']} | {ep['decel']:.2f} | "
                     f"{ep['nudge']:+.2f} | " + " | ".join(
                         f"{ho[lab]['episodes'][k]['vib_rms']:.1f}" for lab in labels) + " |")
    lines.append("| **mean / worst** | | | | " + " | ".join(
        f"{ho[lab]['vib_rms_mean']:.1f} / {ho[lab]['vib_rms_worst']:.1f}" for lab in labels)
        + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--train", action="store_true")
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--directions", type=int, default=8)
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ship", action="store_true", help=f"write {SHIPPED}/{NAME}")
    ap.add_argument("--table", action="store_true")
    a = ap.parse_args(argv)
    if a.train:
        train(a.out, a.iterations, a.directions, a.episodes, seed=a.seed,
              progress=lambda m: print(m, flush=True))
    if a.ship:
        print(f"shipped {ship(a.out)}")
    if a.train or a.table:
        md = table(a.out)
        atomic_write_text(a.out / "heldout.md", md + "\n")
        print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
