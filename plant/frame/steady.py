"""Steady states of the ``four-magnet`` frame model (thesis ch. 5–6).

:func:`frame_steady_state`: damped Newton with the exact AD Jacobian and a residual-based
stop (the frame's modal coordinates are ~1e-5 while contact forces are ~1e4 N, so a
step-size criterion alone stalls at round-off), with continuation from a previous
solution (contacts closed, frame at rest is the default start); :func:`contacts`: per
contact point ``closed`` and ``F_N``.

Parameters are :class:`~plant.params.BrakeParams`; speeds in m/s (the CLI converts).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from plant.errors import SteadyStateError
from plant.frame.model import CONTACT_POINTS
from plant.operating_point import OperatingPoint
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel, pack_params

__all__ = ["RESIDUAL_ATOL", "contacts", "frame_steady_state"]

#: Absolute residual (2-norm of xdot in SI units) accepted as converged: the round-off
#: floor of the model is about 1e-7 (contact forces ~1e4 N on unit modal masses).
RESIDUAL_ATOL = 1e-6


def _newton(model: SymbolicModel, x, u, p, tol: float, max_iter: int):
    x = np.asarray(x, float).copy()
    fx = np.asarray(model.f(x, u, p)).ravel()
    n0 = np.linalg.norm(fx)
    best = n0
    for k in range(1, max_iter + 1):
        J = np.asarray(model.f_and_dfdx(x, u, p)[1])
        try:
            step = np.linalg.solve(J, fx)
        except np.linalg.LinAlgError:
            return x, k, False, best
        lam = 1.0
        while lam > 1e-6:
            xn = x - lam * step
            fn = np.asarray(model.f(xn, u, p)).ravel()
            nn = np.linalg.norm(fn)
            if np.all(np.isfinite(fn)) and nn <= (1 - 1e-4 * lam) * best:
                break
            lam *= 0.5
        else:
            return x, k, best <= max(tol * n0, RESIDUAL_ATOL), best
        x, fx, best = xn, fn, nn
        if best <= max(tol * n0, RESIDUAL_ATOL):
            return x, k, True, best
    return x, max_iter, False, best


def _ptc(model: SymbolicModel, x, u, p, max_iter: int = 400):
    """Pseudo-transient continuation: implicit-Euler steps with a growing time step.

    Follows the (damped) dynamics towards an equilibrium and so jumps over folds of the
    steady-state branch (snap-through of a contact), where plain Newton has no nearby
    root. The result is polished by Newton.
    """
    x = np.asarray(x, float).copy()
    n = len(x)
    fx = np.asarray(model.f(x, u, p)).ravel()
    res = np.linalg.norm(fx)
    dt = 1e-4
    for _ in range(max_iter):
        J = np.asarray(model.f_and_dfdx(x, u, p)[1])
        try:
            dx = np.linalg.solve(np.eye(n) / dt - J, fx)
        except np.linalg.LinAlgError:
            return x, False
        xn = x + dx
        fn = np.asarray(model.f(xn, u, p)).ravel()
        rn = np.linalg.norm(fn)
        if not np.all(np.isfinite(fn)) or rn > 1e3 * max(res, 1.0):
            dt *= 0.25
            if dt < 1e-12:
                return x, False
            continue
        dt = min(dt * min(max(res / max(rn, 1e-300), 0.5), 4.0), 1e6)
        x, fx, res = xn, fn, rn
        if res < 1e-3:
            break
    x, _, ok, _ = _newton(model, x, u, p, 1e-12, 50)
    return x, ok


def _continue(model, x, u, p_from, p_to, tol, max_iter):
    """Adaptive continuation x(p_from) -> x(p_to) along the straight parameter path."""
    s_done, ds, its, ok = 0.0, 0.25, 0, False
    while s_done < 1.0 and ds > 1.0 / 512:
        s_new = min(1.0, s_done + ds)
        xt, k, ok, _ = _newton(model, x, u, (1 - s_new) * p_from + s_new * p_to, tol, max_iter)
        its += k
        if ok:
            x, s_done, ds = xt, s_new, min(0.5, 2 * ds)
        else:
            ds *= 0.5
    return x, s_done >= 1.0, its


def _input_vector(model: SymbolicModel, params: BrakeParams, u) -> np.ndarray:
    """Full input vector from None (nominal), a scalar u_src or a vector.

    A scalar (or None: ``params.u_src``) sets ``u_src``, or every per-loop source
    ``u_src_<loop>`` of a model built with ``loop_sources=True``.
    """
    n = model.n_inputs
    if u is None or np.ndim(u) == 0:
        vec = np.zeros(n)
        idx = [k for k, nm in enumerate(model.input_names)
               if nm == "u_src" or nm.startswith("u_src_")] or [0]
        vec[idx] = float(params.u_src if u is None else u)
        return vec
    vec = np.asarray(u, dtype=float).ravel()
    if vec.size == 1 and n > 1:
        return _input_vector(model, params, float(vec[0]))
    if vec.size != n:
        raise SteadyStateError(
            f"frame steady state: u has {vec.size} entries, model {model.name!r} has "
            f"{n} inputs ({', '.join(model.input_names)})")
    return vec


def frame_steady_state(
    model: SymbolicModel,
    params: BrakeParams,
    x0: np.ndarray | None = None,
    *,
    u: float | Sequence[float] | np.ndarray | None = None,
    tol: float = 1e-12,
    max_iter: int = 50,
    path: Sequence[BrakeParams] = (),
) -> OperatingPoint:
    """Steady state of the frame model, with optional continuation.

    Parameters
    ----------
    model : SymbolicModel
        A ``four-magnet`` model.
    params : BrakeParams
        Parameters of the wanted steady state.
    x0 : array, optional
        Start (default: the model's guess, frame at rest with contacts closed).
    u : float or array, optional
        Source voltage (V), default ``params.u_src``; or the full input vector in the
        order of ``model.input_names`` (e.g. ``u_src, F_cyl_A … F_cyl_D`` of a model
        built with ``cylinder_inputs=True``). A scalar sets ``u_src`` (every
        ``u_src_<loop>`` of a ``loop_sources=True`` model) and leaves the
        per-corner cylinder inputs at 0 N (so ``F_cyl`` alone acts).
    tol : float
        Residual reduction relative to the starting residual.
    max_iter : int
        Newton iterations per continuation step.
    path : sequence of BrakeParams
        Intermediate parameter sets solved first (continuation from ``x0``); if the direct
        solve fails, a 4-step linear path in the packed parameters from ``path[-1]``
        (or from ``params`` at the guess) is tried.

    Raises
    ------
    SteadyStateError
        If Newton fails along the path.
    """
    u_vec = _input_vector(model, params, u)
    p = pack_params(params)
    x = np.asarray(model.guess_fn(u_vec, p)).ravel() if x0 is None else np.asarray(x0, float)
    its = 0
    for pp in path:
        x, k, ok, _ = _newton(model, x, u_vec, pack_params(pp), tol, max_iter)
        its += k
        if not ok:
            raise SteadyStateError("frame steady state: continuation step failed")
    x_start = x
    x, k, ok, res = _newton(model, x, u_vec, p, tol, max_iter)
    its += k
    if not ok and path:
        x, ok, k = _continue(model, x_start, u_vec, pack_params(path[-1]), p, tol, max_iter)
        its += k
    if not ok and x0 is not None:
        xg = np.asarray(model.guess_fn(u_vec, p)).ravel()
        x, k, ok, res = _newton(model, xg, u_vec, p, tol, max_iter)
        its += k
    if not ok:
        # from rest without pick-up welding (contacts closed), then continuation in e_z
        p_from = pack_params(params.replace(e_z=0.0))
        xg = np.asarray(model.guess_fn(u_vec, p_from)).ravel()
        xg, k, ok0, res = _newton(model, xg, u_vec, p_from, tol, max_iter)
        its += k
        if ok0:
            x, ok, k = _continue(model, xg, u_vec, p_from, p, tol, max_iter)
            its += k
    if not ok:
        # fold of the branch (contact snap-through): follow the damped dynamics
        x, ok = _ptc(model, x_start, u_vec, p)
        if not ok and x0 is not None:
            x, ok = _ptc(model, np.asarray(model.guess_fn(u_vec, p)).ravel(), u_vec, p)
    res = float(np.linalg.norm(np.asarray(model.f(x, u_vec, p)).ravel()))
    if not ok or not np.all(np.isfinite(x)):
        raise SteadyStateError(
            f"no steady state of model {model.name!r} found (residual {res:.3g}); start from "
            "a nearby solution (x0) or add intermediate parameter sets (path)"
        )
    fx = np.asarray(model.f(x, u_vec, p)).ravel()
    return OperatingPoint(
        model_name=model.name, x=x, u=u_vec, p=p, params=params,
        state_names=model.state_names, outputs=model.output_values(x, u_vec, p),
        residual=float(np.abs(fx).max()), iterations=its,
    )


def contacts(op: OperatingPoint) -> dict[str, dict[str, float | bool]]:
    """Per contact point (A1, A2, AZG, …): ``closed`` (bool), ``F_N`` (N), ``pen`` (m)."""
    o = op.outputs
    return {c: {"closed": bool(o[f"closed_{c}"] > 0.5), "F_N": float(o[f"F_N_{c}"]),
                "pen": float(o[f"pen_{c}"])} for c in CONTACT_POINTS}
