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
from plant.frame.geometry import CONTACT_POINTS
from plant.newton import NewtonResult, damped_newton, parameter_continuation, pseudo_transient
from plant.operating_point import OperatingPoint
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel, pack_params
from plant.units import ms_to_kmh

__all__ = ["RESIDUAL_ATOL", "contacts", "frame_steady_state"]

#: Absolute residual (2-norm of xdot in SI units) accepted as converged: the round-off
#: floor of the model is about 1e-7 (contact forces ~1e4 N on unit modal masses).
RESIDUAL_ATOL = 1e-6


def _newton(model: SymbolicModel, x, u, p, tol: float, max_iter: int):
    """The frame's Newton criterion (:func:`plant.newton.damped_newton`): residual
    reduced by ``tol`` relative or below :data:`RESIDUAL_ATOL`; (x, its, ok, residual)."""
    r = damped_newton(model, x, u, p, step_tol=None, res_rtol=tol, res_atol=RESIDUAL_ATOL,
                      max_iter=max_iter, min_lambda=1e-6, check_start=False)
    return r.x, r.iterations, r.converged, r.residual


def _ptc(model: SymbolicModel, x, u, p):
    """Pseudo-transient continuation (:func:`plant.newton.pseudo_transient`) polished by
    the frame's Newton; (x, ok)."""
    r = pseudo_transient(model, x, u, p, polish=lambda xs: damped_newton(
        model, xs, u, p, step_tol=None, res_rtol=1e-12, res_atol=RESIDUAL_ATOL,
        max_iter=50, min_lambda=1e-6, check_start=False))
    return r.x, r.converged


def _continue(model, x, u, p_from, p_to, tol, max_iter):
    """Adaptive continuation x(p_from) -> x(p_to) (:func:`plant.newton.parameter_continuation`)."""
    def solve(xs, pp):
        xx, k, ok, res = _newton(model, xs, u, pp, tol, max_iter)
        return NewtonResult(xx, k, ok, res)

    x, ok, its = parameter_continuation(solve, x, p_from, p_to, ds0=0.25, ds_min=1.0 / 512,
                                        ds_max=0.5)
    return x, ok, its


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
        where = (f"at v = {ms_to_kmh(params.v):.4g} km/h, e_z = {params.e_z * 1e3:.4g} mm, "
                 f"mu {params.mu_level if params.friction_law == 'fit' else params.friction_law}")
        hint = (" (above about 1.5 mm of pick-up welding, beyond the thesis' 0-1 mm, the "
                "contacts switch and Newton, continuation from e_z = 0 and pseudo-transient "
                "continuation can all miss the branch)" if params.e_z > 1.4e-3 else "")
        raise SteadyStateError(
            f"no steady state of model {model.name!r} found {where} (residual {res:.3g})"
            f"{hint}; start from a nearby solution (x0) or add intermediate parameter sets "
            "(path)"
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
