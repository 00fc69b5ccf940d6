"""Passive design optimisation over an operating envelope (docs/envelope.md).

Problem, per wiring choice w and required margin m (1/s)::

    maximise    mean over the grid of F_B(theta; v, mu)         (steady brake force)
    subject to  s_beta(theta; v, mu) <= -m   at every grid point (v, mu)
                lower <= theta <= upper

on the fast ``four-magnet-lever`` model, where s_beta is the smooth upper bound of the
spectral abscissa (:func:`plant.lever4_design.soft_abscissa`). Gradients are exact:
implicit-function theorem for the steady state, casadi AD for the second derivatives,
the eigenvector formula for the eigenvalues. The NLP is solved by IPOPT (casadi
``nlpsol``) through a casadi ``Callback`` that supplies the exact Jacobian; if IPOPT ends
without a feasible point, a derivative-free fallback (COBYLA, scipy) restarts from the
best point seen. The discrete wiring choice is enumerated (derivative-free outer loop).

Solving for every margin of ``pareto_margins`` gives the Pareto front brake force vs
margin. The optimum at the required margin is then verified on the ``four-magnet``
flexible frame over speed x mu level x e_z (:func:`plant.frame.stability_map.stability_map`),
and optionally in the frame braking scenario (stop contact).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import scipy.optimize as so
from numpy.typing import ArrayLike

from mtbctl.common import resolve_params
from mtbctl.envelope.spec import EnvelopeSpec
from plant.errors import SteadyStateError
from plant.lever4_design import (
    DESIGN_VARIABLES,
    lever_design_model,
    soft_abscissa,
)
from plant.symbolic import pack_params
from plant.units import kmh_to_ms

__all__ = [
    "EnvelopeProblem",
    "ParetoPoint",
    "optimise_envelope",
    "solve_margin",
    "verify_on_frame",
]

Progress = Callable[[str, float], None]
"""progress(message, fraction done in [0, 1])."""


class EnvelopeProblem:
    """Envelope grid of one wiring on the lever model, with exact gradients.

    Parameters
    ----------
    spec : EnvelopeSpec
        The envelope.
    wiring : str
        Wiring choice (netlist name or grouping).
    beta : float
        Sharpness of the soft spectral abscissa (s).
    """

    def __init__(self, spec: EnvelopeSpec, wiring: str, beta: float = 20.0) -> None:
        self.spec = spec
        self.wiring = wiring
        self.beta = beta
        self.free = spec.free
        self.idx = [list(DESIGN_VARIABLES).index(k) for k in self.free]
        self.lower = np.array([spec.variables[k].lower for k in self.free])
        self.upper = np.array([spec.variables[k].upper for k in self.free])
        self.theta0 = np.array([spec.variables[k].start for k in DESIGN_VARIABLES])
        self.points: list[tuple[float, str, np.ndarray, Any]] = []
        for mu in spec.mu_levels:
            for v in spec.speeds_kmh:
                p = resolve_params(spec.preset, [f"{k}={val}" for k, val in
                                                 spec.params.items()], None, v, mu)
                dm = lever_design_model(wiring, p.friction_law, p.mu_level,
                                        p.damping_convention)
                self.points.append((v, mu, pack_params(p), dm))
        self._x: list[np.ndarray | None] = [None] * len(self.points)
        self._cache: dict[bytes, dict[str, Any]] = {}
        self.evaluations = 0

    # --- design vector ------------------------------------------------------------------
    def theta(self, z: ArrayLike) -> np.ndarray:
        """Full design vector from the free variables scaled to [0, 1]."""
        th = self.theta0.copy()
        th[self.idx] = self.lower + np.asarray(z, float) * (self.upper - self.lower)
        return th

    def z_of(self, theta: ArrayLike) -> np.ndarray:
        """Scaled free variables of a full design vector."""
        th = np.asarray(theta, float)[self.idx]
        return (th - self.lower) / (self.upper - self.lower)

    # --- evaluation ---------------------------------------------------------------------
    def evaluate(self, z_in: ArrayLike) -> dict[str, Any]:
        """Mean brake force, soft and true abscissa per point, and their z-gradients.

        Returns
        -------
        dict
            ``F_B`` (N, mean), ``dF_B`` (N per unit z), ``s`` (1/s per point), ``ds``
            (points x free), ``max_re`` (1/s per point), ``F_B_points`` (N per point).
        """
        z = np.asarray(z_in, float)
        key = z.tobytes()
        if key in self._cache:
            return self._cache[key]
        th = self.theta(z)
        scale = self.upper - self.lower
        n = len(self.points)
        s, ds, mr, fb = np.zeros(n), np.zeros((n, len(self.free))), np.zeros(n), np.zeros(n)
        dfb = np.zeros(len(self.free))
        for k, (_, _, p, dm) in enumerate(self.points):
            try:
                pt = dm.evaluate(p, th, self._x[k])
            except SteadyStateError:
                pt = dm.evaluate(p, th, None)
            self._x[k] = pt.x
            sk, gk = soft_abscissa(pt.eigenvalues, pt.d_eigenvalues, self.beta)
            s[k], mr[k], fb[k] = sk, pt.max_re, pt.F_B
            ds[k] = gk[self.idx] * scale
            dfb += pt.dF_B[self.idx] * scale
        out = {"F_B": float(fb.mean()), "dF_B": dfb / n, "s": s, "ds": ds, "max_re": mr,
               "F_B_points": fb, "theta": th}
        self.evaluations += 1
        if len(self._cache) > 256:
            self._cache.clear()
        self._cache[key] = out
        return out


class _Values(ca.Callback):
    """casadi Callback: z -> [mean F_B / F_ref; s_1 ... s_n] with an exact Jacobian."""

    def __init__(self, prob: EnvelopeProblem, F_ref: float) -> None:
        ca.Callback.__init__(self)
        self.prob, self.F_ref = prob, F_ref
        self.nz, self.ny = len(prob.free), 1 + len(prob.points)
        self._jac: _Jacobian | None = None
        self.construct("envelope_values", {"enable_fd": False})

    def get_n_in(self):
        return 1

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.nz, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self.ny, 1)

    def eval(self, arg):
        r = self.prob.evaluate(np.asarray(arg[0]).ravel())
        return [ca.DM(np.concatenate([[r["F_B"] / self.F_ref], r["s"]]))]

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _Jacobian(name, self.prob, self.F_ref, self.nz, self.ny, opts)
        return self._jac


class _Jacobian(ca.Callback):
    def __init__(self, name, prob, F_ref, nz, ny, opts) -> None:
        ca.Callback.__init__(self)
        self.prob, self.F_ref, self.nz, self.ny = prob, F_ref, nz, ny
        self.construct(name, opts)

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 1

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.nz, 1) if i == 0 else ca.Sparsity(self.ny, 1)

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(self.ny, self.nz)

    def eval(self, arg):
        r = self.prob.evaluate(np.asarray(arg[0]).ravel())
        return [ca.DM(np.vstack([r["dF_B"][None, :] / self.F_ref, r["ds"]]))]


@dataclass
class ParetoPoint:
    """One optimised design at one required margin.

    Attributes
    ----------
    wiring : str
        Wiring choice.
    margin : float
        Required margin (1/s).
    theta : dict
        Design variables (SI).
    F_B_mean : float
        Mean steady brake force over the lever grid (N).
    max_re : float
        Largest Re lambda over the grid (1/s); the achieved margin is ``-max_re``.
    feasible : bool
        Every grid point meets s_beta <= -margin (to 1e-6).
    solver : str
        ``ipopt``, ``cobyla`` (derivative-free fallback) or ``start`` (the start was
        already optimal / nothing free).
    iterations : int
        Function evaluations used.
    """

    wiring: str
    margin: float
    theta: dict[str, float]
    F_B_mean: float
    max_re: float
    feasible: bool
    solver: str
    iterations: int
    worst_point: dict[str, Any] = field(default_factory=dict)


def solve_margin(prob: EnvelopeProblem, margin: float, z0: ArrayLike | None = None,
                 max_iter: int = 60) -> ParetoPoint:
    """Maximise the mean brake force subject to s_beta <= -margin on ``prob``'s grid."""
    nz = len(prob.free)
    z_start = np.clip(prob.z_of(prob.theta0) if z0 is None else np.asarray(z0, float), 0, 1)
    ev0 = prob.evaluations
    F_ref = max(prob.evaluate(z_start)["F_B"], 1.0)
    solver = "start"
    z = z_start
    if nz:
        cb = _Values(prob, F_ref)
        zs = ca.MX.sym("z", nz)
        y = cb(zs)
        nlp = {"x": zs, "f": -y[0], "g": y[1:]}
        opts: dict[str, Any] = {
            "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.hessian_approximation": "limited-memory",
            "ipopt.max_iter": max_iter, "ipopt.tol": 1e-6, "ipopt.constr_viol_tol": 1e-6}
        S = ca.nlpsol("envelope", "ipopt", nlp, opts)
        try:
            sol = S(x0=z_start, lbx=0.0, ubx=1.0, lbg=-np.inf, ubg=-margin)
            z = np.clip(np.asarray(sol["x"]).ravel(), 0.0, 1.0)
            solver = "ipopt"
        except RuntimeError:
            z = z_start
        r = prob.evaluate(z)
        if not np.all(r["s"] <= -margin + 1e-6):
            # derivative-free fallback from the least infeasible of start and IPOPT's end
            cands = [z_start, z]
            viol = [float(np.max(prob.evaluate(c)["s"] + margin)) for c in cands]
            zc = cands[int(np.argmin(viol))]
            cons = [{"type": "ineq", "fun": lambda q: -margin - prob.evaluate(
                np.clip(q, 0, 1))["s"]},
                {"type": "ineq", "fun": lambda q: q}, {"type": "ineq", "fun": lambda q: 1 - q}]
            res = so.minimize(lambda q: -prob.evaluate(np.clip(q, 0, 1))["F_B"] / F_ref, zc,
                              method="COBYLA", constraints=cons,
                              options={"maxiter": 200, "rhobeg": 0.2})
            zf = np.clip(res.x, 0, 1)
            if np.max(prob.evaluate(zf)["s"] + margin) < np.max(r["s"] + margin):
                z, solver = zf, "cobyla"
    r = prob.evaluate(z)
    k = int(np.argmax(r["max_re"]))
    v, mu = prob.points[k][0], prob.points[k][1]
    return ParetoPoint(
        wiring=prob.wiring, margin=float(margin),
        theta={n: float(x) for n, x in zip(DESIGN_VARIABLES, r["theta"], strict=True)},
        F_B_mean=r["F_B"], max_re=float(np.max(r["max_re"])),
        feasible=bool(np.all(r["s"] <= -margin + 1e-6)), solver=solver,
        iterations=prob.evaluations - ev0,
        worst_point={"speed_kmh": v, "mu_level": mu, "max_re": float(r["max_re"][k])},
    )


def solve_min_change(prob: EnvelopeProblem, margin: float, F_min: float,
                     theta_ref: Sequence[float], max_iter: int = 80) -> ParetoPoint | None:
    """Smallest change from ``theta_ref`` that meets the margin at >= ``F_min`` brake force.

    Minimises sum(((theta - theta_ref) / (upper - lower))^2) over the free variables
    subject to s_beta <= -margin at every grid point and mean F_B >= F_min (IPOPT, exact
    gradients). Returns None when IPOPT finds no feasible point.
    """
    nz = len(prob.free)
    if not nz:
        return None
    z_ref = prob.z_of(theta_ref)
    ev0 = prob.evaluations
    F_ref = max(F_min, 1.0)
    cb = _Values(prob, F_ref)
    zs = ca.MX.sym("z", nz)
    y = cb(zs)
    nlp = {"x": zs, "f": ca.sumsqr(zs - z_ref), "g": ca.vertcat(-y[0], y[1:])}
    opts: dict[str, Any] = {
        "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
        "ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": max_iter,
        "ipopt.tol": 1e-7, "ipopt.constr_viol_tol": 1e-6}
    S = ca.nlpsol("min_change", "ipopt", nlp, opts)
    best = None
    for z0 in (np.clip(z_ref, 0, 1), np.ones(nz), np.full(nz, 0.5)):
        try:
            sol = S(x0=z0, lbx=0.0, ubx=1.0, lbg=-np.inf,
                    ubg=np.concatenate([[-F_min / F_ref], np.full(len(prob.points), -margin)]))
        except RuntimeError:
            continue
        z = np.clip(np.asarray(sol["x"]).ravel(), 0, 1)
        r = prob.evaluate(z)
        ok = bool(np.all(r["s"] <= -margin + 1e-6) and r["F_B"] >= F_min * (1 - 1e-6))
        dist = float(np.sum((z - z_ref) ** 2))
        if ok and (best is None or dist < best[0] - 1e-9):
            best = (dist, z)
    if best is None:
        return None
    r = prob.evaluate(best[1])
    k = int(np.argmax(r["max_re"]))
    return ParetoPoint(
        wiring=prob.wiring, margin=float(margin),
        theta={n: float(x) for n, x in zip(DESIGN_VARIABLES, r["theta"], strict=True)},
        F_B_mean=r["F_B"], max_re=float(np.max(r["max_re"])), feasible=True,
        solver="ipopt-min-change", iterations=prob.evaluations - ev0,
        worst_point={"speed_kmh": prob.points[k][0], "mu_level": prob.points[k][1],
                     "max_re": float(r["max_re"][k])})


def baseline(spec: EnvelopeSpec) -> ParetoPoint:
    """The original design (wiring ``original``, factors 1, preset F_cyl and u_src)."""
    prob = EnvelopeProblem(spec, "original")
    th0 = prob.theta0.copy()
    th0[0] = th0[1] = 1.0
    p = resolve_params(spec.preset, [f"{k}={v}" for k, v in spec.params.items()], None)
    th0[2], th0[3] = p.F_cyl, p.u_src
    prob.theta0 = th0
    r = prob.evaluate(prob.z_of(th0))  # may lie outside the bounds: it is the reference
    k = int(np.argmax(r["max_re"]))
    return ParetoPoint("original", -float(np.max(r["max_re"])),
                       {n: float(x) for n, x in zip(DESIGN_VARIABLES, r["theta"],
                                                    strict=True)},
                       r["F_B"], float(np.max(r["max_re"])),
                       bool(np.max(r["max_re"]) < 0), "start", 1,
                       {"speed_kmh": prob.points[k][0], "mu_level": prob.points[k][1],
                        "max_re": float(r["max_re"][k])})


def optimise_envelope(spec: EnvelopeSpec, progress: Progress | None = None,
                      beta: float = 20.0) -> dict[str, Any]:
    """Pareto front (brake force vs margin) for every wiring and the optimum.

    Returns
    -------
    dict
        ``baseline`` (ParetoPoint of the original design), ``points`` (every
        ParetoPoint), ``front`` (indices of the non-dominated feasible points: larger
        F_B_mean and larger margin better), ``optimum`` (index of the feasible point with
        the largest F_B_mean at ``spec.margin``, or None), ``wall_s``.
    """
    t0 = time.perf_counter()
    base = baseline(spec)
    pts: list[ParetoPoint] = []
    total = len(spec.wirings) * len(spec.pareto_margins)
    done = 0
    for w in spec.wirings:
        prob = EnvelopeProblem(spec, w, beta)
        z_prev = None
        for m in spec.pareto_margins:
            if progress:
                progress(f"{w}: margin {m:g} 1/s", done / total)
            best = None
            starts: list[np.ndarray] = [z_prev] if z_prev is not None else []
            starts += [prob.z_of(prob.theta0), np.full(len(prob.free), 0.5)]
            for z0 in starts:
                pt = solve_margin(prob, m, z0)
                if best is None or (pt.feasible, pt.F_B_mean) > (best.feasible, best.F_B_mean):
                    best = pt
                if best.feasible and z0 is z_prev:
                    break
            assert best is not None
            pts.append(best)
            if best.feasible:
                z_prev = prob.z_of([best.theta[k] for k in DESIGN_VARIABLES])
            done += 1
    if progress:
        progress("optimised", 1.0)
    min_change = []
    th_ref = [base.theta[k] for k in DESIGN_VARIABLES]
    for w in spec.wirings:
        if progress:
            progress(f"{w}: smallest change", 1.0)
        mc = solve_min_change(EnvelopeProblem(spec, w, beta), spec.margin, base.F_B_mean,
                              th_ref)
        if mc is not None:
            min_change.append(mc)
    feas = [i for i, p in enumerate(pts) if p.feasible]
    front = _front([(pts[i].F_B_mean, -pts[i].max_re) for i in feas])
    at = [i for i in feas if pts[i].margin == spec.margin]
    opt = max(at, key=lambda i: pts[i].F_B_mean) if at else None
    return {"baseline": base, "points": pts, "front": [feas[i] for i in front],
            "optimum": opt, "min_change": min_change, "wall_s": time.perf_counter() - t0}


def _front(vals: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of points not dominated when maximising both coordinates."""
    out: list[int] = []
    for i, (a, b) in enumerate(vals):
        dominated = any((c >= a and d >= b) and (c > a or d > b)
                        for j, (c, d) in enumerate(vals) if j != i)
        duplicate = any(abs(vals[j][0] - a) <= 1e-6 * max(abs(a), 1.0)
                        and abs(vals[j][1] - b) <= 1e-6 for j in out)
        if not dominated and not duplicate:
            out.append(i)
    return sorted(out, key=lambda i: vals[i][1])


def verify_on_frame(spec: EnvelopeSpec, theta: dict[str, float], wiring: str,
                    progress: Progress | None = None, name: str = "optimum",
                    threads: int = 1) -> dict[str, Any]:
    """Max Re lambda and brake force of a design on the flexible frame over the envelope.

    The frame preset (``spec.frame_preset`` with ``frame_params``) gets the design's
    ``F_cyl`` and ``u_src``; its stiffness and lever factors build the frame model
    (:class:`plant.designs.Design`). Grid: ``spec.speeds_kmh`` x ``spec.mu_levels`` x
    ``spec.e_z_mm`` (speeds continued from the fastest).

    Returns
    -------
    dict
        ``max_re`` (1/s, over the grid, every mode below 60 Hz), ``unstable_points``
        (count), ``max_re_asym2`` and ``unstable_points_asym2`` (the 28 Hz mode alone;
        NaN where the labelling finds no asym2), ``n_points``,
        ``F_B_mean`` (N), ``per_level`` {mu: {"max_re", "F_B_mean", "max_re_grid"}},
        ``worst`` {speed_kmh, mu_level, e_z_mm, max_re}, ``wall_s``.
    """
    from plant.designs import Design
    from plant.frame.stability_map import stability_map

    t0 = time.perf_counter()
    d = Design(name, f"envelope design {name}", netlist=wiring,
               stiffness_factor=float(theta["stiffness_factor"]),
               lever_factor=float(theta["lever_factor"]))
    out: dict[str, Any] = {"per_level": {}, "design": {"wiring": wiring, **theta}}
    speeds = sorted(spec.speeds_kmh, reverse=True)
    all_re, all_fb, all_a2 = [], [], []
    worst: dict[str, Any] = {"max_re": -math.inf}
    for k, mu in enumerate(spec.mu_levels):
        if progress:
            progress(f"frame {name}: mu {mu}", k / len(spec.mu_levels))
        sets = [f"{a}={b}" for a, b in spec.frame_params.items()]
        sets += [f"F_cyl={theta['F_cyl']}", f"u_src={theta['u_src']}"]
        p = resolve_params(spec.frame_preset, sets, None, speeds[0], mu)
        model = _frame(d, p)
        sm = stability_map(model, p, [kmh_to_ms(v) for v in speeds],
                           [e * 1e-3 for e in spec.e_z_mm], labels=("asym2",),
                           threads=threads)
        re = np.asarray(sm["max_re"])
        re_a2 = np.asarray(sm["re_asym2"])
        all_a2.append(re_a2)
        fb = np.asarray(sm["F_B"])
        all_re.append(re)
        all_fb.append(fb)
        i, j = np.unravel_index(np.nanargmax(re), re.shape)
        if re[i, j] > worst["max_re"]:
            worst = {"speed_kmh": speeds[i], "mu_level": mu, "e_z_mm": spec.e_z_mm[j],
                     "max_re": float(re[i, j])}
        out["per_level"][mu] = {"max_re": float(np.nanmax(re)),
                                "max_re_asym2": _nanmax(re_a2),
                                "F_B_mean": float(np.nanmean(fb)),
                                "max_re_grid": re.tolist(), "converged": bool(
                                    np.all(sm["converged"]))}
    re_all = np.concatenate([r.ravel() for r in all_re])
    out.update({
        "speeds_kmh": speeds, "e_z_mm": list(spec.e_z_mm),
        "max_re": float(np.nanmax(re_all)),
        "unstable_points": int(np.sum(re_all > 0)), "n_points": int(re_all.size),
        "max_re_asym2": _nanmax(np.concatenate([a.ravel() for a in all_a2])),
        "unstable_points_asym2": int(np.sum(np.concatenate([a.ravel() for a in all_a2]) > 0)),
        "failed_points": int(np.sum(~np.isfinite(re_all))),
        "F_B_mean": float(np.nanmean(np.concatenate([f.ravel() for f in all_fb]))),
        "worst": worst, "wall_s": time.perf_counter() - t0,
    })
    if progress:
        progress(f"frame {name}: done", 1.0)
    return out


def _nanmax(a: np.ndarray) -> float:
    """Largest finite value (NaN if none, e.g. no mode labelled asym2)."""
    a = np.asarray(a, float)
    return float(np.max(a[np.isfinite(a)])) if np.any(np.isfinite(a)) else float("nan")


def _frame(design, params):
    from plant.frame.model import frame_model

    return frame_model(design, params)


def frame_braking_check(spec: EnvelopeSpec, theta: dict[str, float], wiring: str,
                        e_z_mm: float = 0.45, mu_level: str = "mean") -> dict[str, Any]:
    """Frame braking run 43.2 km/h -> 0 (steady start + 0.1 mm asym2 nudge): stop contact.

    Returns
    -------
    dict
        ``stop_contact_losses`` {A, C} (counts), ``envelope_max_N`` (F_B vibration
        envelope, N), ``onset_t`` (s or None), ``e_z_mm``, ``mu_level``, ``wall_s``.
    """
    from plant.designs import Design
    from plant.frame.manoeuvre import braking_manoeuvre

    t0 = time.perf_counter()
    d = Design("check", "envelope design", netlist=wiring,
               stiffness_factor=float(theta["stiffness_factor"]),
               lever_factor=float(theta["lever_factor"]))
    sets = [f"{a}={b}" for a, b in spec.frame_params.items()]
    sets += [f"F_cyl={theta['F_cyl']}", f"u_src={theta['u_src']}", f"e_z={e_z_mm * 1e-3}"]
    p = resolve_params(spec.frame_preset, sets, None, None, mu_level)
    _, summ = braking_manoeuvre(_frame(d, p), p, start="steady", nudge_m=1e-4)
    losses = dict(summ.stop_contact_losses)
    return {"stop_contact_losses": losses, "lost_contact": bool(sum(losses.values()) > 0),
            "envelope_max_N": float(summ.envelope_max_N), "onset_t": summ.onset_t,
            "e_z_mm": e_z_mm, "mu_level": mu_level, "wall_s": time.perf_counter() - t0}
