"""The one Newton solver of the suite: steady states f(x, u, p) = 0 of any model.

Everything that looks for a steady state goes through this module:

- :func:`damped_newton` — Newton with the exact AD Jacobian and a backtracking line
  search on ‖f‖; it stops on a small step (relative to the state scale, the criterion of
  the lever and double models) or on a small residual (relative to the starting residual
  or absolute, the criterion of the frame model, whose modal coordinates are ~1e-5 while
  contact forces are ~1e4 N, so a step criterion alone stalls at round-off);
- :func:`batched_newton` — the same iteration on many columns at once (one mapped
  casadi call per iteration, per-column line search), for maps and sweeps;
- :func:`unrolled_newton` — a fixed number of full Newton steps written symbolically
  (casadi SX), for the vectorised maps of :mod:`plant.batch`, where one mapped,
  compiled call replaces thousands of Python-level iterations;
- :func:`parameter_continuation` — adaptive natural-parameter continuation along the
  straight line between two packed parameter vectors;
- :func:`newton_homotopy` — the global (Newton) homotopy
  H(x, s) = f(x) − (1 − s) f(x0), traced from s = 0 (x = x0) to s = 1;
- :func:`pseudo_transient` — implicit-Euler steps with a growing step size (follows the
  damped dynamics over folds of the steady-state branch, e.g. a contact snapping open);
- :func:`solve_with_fallbacks` — the chain the operating-point finders use before they
  give up: Newton from the start, source-voltage continuation, the Newton homotopy, and
  speed continuation from solved neighbours at higher speeds (friction softens there).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from plant.symbolic import PARAM_NAMES, SymbolicModel

__all__ = [
    "NewtonResult",
    "batched_newton",
    "damped_newton",
    "newton_homotopy",
    "parameter_continuation",
    "pseudo_transient",
    "solve_with_fallbacks",
    "unrolled_newton",
]


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of a Newton iteration.

    Attributes
    ----------
    x : numpy.ndarray
        Last iterate (the solution if ``converged``).
    iterations : int
        Newton iterations used.
    converged : bool
        Whether a stop criterion was met with a finite state.
    residual : float
        2-norm of f at ``x``.
    """

    x: np.ndarray
    iterations: int
    converged: bool
    residual: float


def _fj(model: SymbolicModel, x, u, p):
    """f and the exact df/dx at one point: compiled through the model's local form
    (:mod:`plant.evaluator`) where it has one, else the model's casadi function."""
    ev = _evaluator(model)
    if ev is not None:
        return ev.f(x, u, p)[0], ev.jac(x, u, p)[0]
    fx, J = model.f_and_dfdx(x, u, p)
    return np.asarray(fx).ravel(), np.asarray(J)


def _f(model: SymbolicModel, x, u, p) -> np.ndarray:
    """f at one point (compiled where the model has a local form)."""
    ev = _evaluator(model)
    if ev is not None:
        return ev.f(x, u, p)[0]
    return np.asarray(model.f(x, u, p)).ravel()


def _evaluator(model: SymbolicModel):
    from plant.evaluator import evaluator

    return evaluator(model)


def damped_newton(
    model: SymbolicModel, x0, u, p, *,
    step_tol: float | None = 1e-13,
    res_rtol: float | None = None,
    res_atol: float = 0.0,
    max_iter: int = 60,
    min_lambda: float = 1e-4,
    shift: np.ndarray | None = None,
    check_start: bool = True,
    fj: Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    | None = None,
    f: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> NewtonResult:
    """Damped Newton iteration on f(x, u, p) − shift = 0.

    Parameters
    ----------
    model : SymbolicModel
        The model (its compiled ``f`` and ``f_and_dfdx``).
    x0, u, p : array_like
        Start, inputs and packed parameters.
    step_tol : float or None
        Stop when every component of the step is below ``step_tol`` times the running
        state scale (None: no step criterion).
    res_rtol : float or None
        Stop when ‖f‖ ≤ max(res_rtol · ‖f(x0)‖, res_atol) (None: no residual criterion).
    res_atol : float
        Absolute residual accepted with ``res_rtol``.
    max_iter : int
        Maximum number of iterations.
    min_lambda : float
        Smallest line-search factor; below it the iteration stops (not converged unless
        a criterion already holds).
    shift : array, optional
        Constant subtracted from f (used by :func:`newton_homotopy`).
    check_start : bool
        Accept ``x0`` without an iteration if it meets the residual criterion.
    fj, f : callable, optional
        ``fj(x, u, p) -> (f, df/dx)`` and ``f(x, u, p) -> f`` as numpy arrays, e.g. a
        compiled evaluation of the same model (default: the model's own functions).

    Returns
    -------
    NewtonResult
    """
    eval_fj = fj if fj is not None else (lambda x, u, p: _fj(model, x, u, p))
    eval_f = f if f is not None else (lambda x, u, p: _f(model, x, u, p))
    x = np.asarray(x0, dtype=float).copy()
    c = 0.0 if shift is None else np.asarray(shift, float)
    fx, J = eval_fj(x, u, p)
    fx = fx - c
    norm = n0 = float(np.linalg.norm(fx))
    scale = np.maximum(np.abs(x), 1e-12)

    def res_ok(nrm: float) -> bool:
        return res_rtol is not None and nrm <= max(res_rtol * n0, res_atol)

    if check_start and res_ok(norm) and np.all(np.isfinite(x)):
        return NewtonResult(x, 0, True, norm)
    for k in range(1, max_iter + 1):
        try:
            step = np.linalg.solve(J, fx)
        except np.linalg.LinAlgError:
            return NewtonResult(x, k, False, norm)
        lam = 1.0
        while True:
            x_new = x - lam * step
            f_new = eval_f(x_new, u, p) - c
            n_new = float(np.linalg.norm(f_new))
            if np.all(np.isfinite(f_new)) and n_new <= (1 - 1e-4 * lam) * norm:
                break
            lam *= 0.5
            if lam < min_lambda:
                break
        if lam < min_lambda:
            if step_tol is None:  # residual criterion only: keep the best iterate
                return NewtonResult(x, k, res_ok(norm), norm)
            lam *= 2.0  # the plain Newton update with the smallest damping
            x_new = x - lam * step
            f_new = eval_f(x_new, u, p) - c
            n_new = float(np.linalg.norm(f_new))
        x, fx, norm = x_new, f_new, n_new
        scale = np.maximum(scale, np.abs(x))
        finite = bool(np.all(np.isfinite(x)))
        if res_ok(norm):
            return NewtonResult(x, k, finite, norm)
        if step_tol is not None and np.all(
                np.abs(lam * step) <= step_tol * np.maximum(scale, 1e-300)):
            return NewtonResult(x, k, finite, norm)
        if not finite:
            return NewtonResult(x, k, False, norm)
        J = eval_fj(x, u, p)[1]
    return NewtonResult(x, max_iter, False, norm)


def parameter_continuation(
    solve: Callable[[np.ndarray, np.ndarray], NewtonResult],
    x: np.ndarray, p_from: np.ndarray, p_to: np.ndarray, *,
    ds0: float = 0.25, ds_min: float = 1.0 / 512, ds_max: float = 0.5,
) -> tuple[np.ndarray, bool, int]:
    """Adaptive continuation x(p_from) → x(p_to) along the straight parameter path.

    Parameters
    ----------
    solve : callable
        ``solve(x_start, p) -> NewtonResult`` (a corrector).
    x : numpy.ndarray
        Solution at ``p_from``.
    p_from, p_to : numpy.ndarray
        Packed parameter vectors.
    ds0, ds_min, ds_max : float
        Initial step, the step at or below which the continuation gives up, and the
        largest step in the path parameter s ∈ [0, 1].

    Returns
    -------
    (numpy.ndarray, bool, int)
        Last solution, whether ``p_to`` was reached, Newton iterations used.
    """
    s_done, ds, its = 0.0, ds0, 0
    while s_done < 1.0 and ds > ds_min:
        s_new = min(1.0, s_done + ds)
        r = solve(x, (1 - s_new) * p_from + s_new * p_to)
        its += r.iterations
        if r.converged:
            x, s_done, ds = r.x, s_new, min(ds_max, 2 * ds)
        else:
            ds *= 0.5
    return x, s_done >= 1.0, its


def newton_homotopy(model: SymbolicModel, x0, u, p,
                    polish: Callable[[np.ndarray], NewtonResult] | None = None, *,
                    ds_max: float = 0.125, ds_min: float = 1e-3) -> NewtonResult:
    """Trace H(x, s) = f(x) − (1 − s) f(x0) = 0 from s = 0 (x = x0) to s = 1.

    A global homotopy: every point of the path solves a shifted problem, so each Newton
    correction starts next to a root. Steps in s are adaptive (halved on failure,
    doubled on success up to ``ds_max``). The end point is polished by
    ``polish(x) -> NewtonResult`` (default: :func:`damped_newton` with its step
    criterion).
    """
    x = np.asarray(x0, float).copy()
    f0 = _f(model, x, u, p)
    s, ds, its = 0.0, ds_max, 0
    while s < 1.0 and ds >= ds_min:
        s_new = min(1.0, s + ds)
        r = damped_newton(model, x, u, p, shift=(1 - s_new) * f0, step_tol=1e-10,
                          max_iter=30)
        its += r.iterations
        if r.converged:
            x, s, ds = r.x, s_new, min(ds_max, 2 * ds)
        else:
            ds *= 0.5
    if s < 1.0:
        return NewtonResult(x, its, False, float(np.linalg.norm(f0)))
    r = damped_newton(model, x, u, p) if polish is None else polish(x)
    return NewtonResult(r.x, its + r.iterations, r.converged, r.residual)


def pseudo_transient(model: SymbolicModel, x, u, p, *, max_iter: int = 400,
                     res_stop: float = 1e-3, polish: Callable | None = None
                     ) -> NewtonResult:
    """Pseudo-transient continuation: implicit-Euler steps with a growing time step.

    Follows the (damped) dynamics towards an equilibrium and so jumps over folds of the
    steady-state branch (snap-through of a contact), where plain Newton has no nearby
    root. The result is polished by ``polish(x) -> NewtonResult`` (default: residual
    Newton to 1e-12 relative).
    """
    x = np.asarray(x, float).copy()
    n = len(x)
    fx = _f(model, x, u, p)
    res = float(np.linalg.norm(fx))
    dt = 1e-4
    its = 0
    for its in range(1, max_iter + 1):
        J = _fj(model, x, u, p)[1]
        try:
            dx = np.linalg.solve(np.eye(n) / dt - J, fx)
        except np.linalg.LinAlgError:
            return NewtonResult(x, its, False, res)
        xn = x + dx
        fn = _f(model, xn, u, p)
        rn = float(np.linalg.norm(fn))
        if not np.all(np.isfinite(fn)) or rn > 1e3 * max(res, 1.0):
            dt *= 0.25
            if dt < 1e-12:
                return NewtonResult(x, its, False, res)
            continue
        dt = min(dt * min(max(res / max(rn, 1e-300), 0.5), 4.0), 1e6)
        x, fx, res = xn, fn, rn
        if res < res_stop:
            break
    if polish is None:
        return damped_newton(model, x, u, p, step_tol=None, res_rtol=1e-12, max_iter=50)
    return polish(x)


def solve_with_fallbacks(
    model: SymbolicModel, x0: np.ndarray, u: np.ndarray, p: np.ndarray,
    newton: Callable[[np.ndarray, np.ndarray, np.ndarray], NewtonResult],
    guess: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
    speed_factors: Sequence[float] = (1.5, 2.0, 3.0, 5.0, 8.0),
) -> tuple[NewtonResult, str]:
    """Newton, then continuation and homotopy fallbacks, until one converges.

    Parameters
    ----------
    model : SymbolicModel
        The model.
    x0, u, p : numpy.ndarray
        Start, inputs and packed parameters.
    newton : callable
        Corrector ``newton(x_start, u, p) -> NewtonResult`` with the caller's stop
        criteria.
    guess : callable, optional
        ``guess(u, p) -> x`` start for other inputs/parameters (default
        ``model.guess_fn``).
    speed_factors : sequence of float
        Speeds (multiples of ``p``'s speed ``v``) tried as solved neighbours for the
        speed continuation.

    Returns
    -------
    (NewtonResult, str)
        The last result and the method that produced it (``newton``, ``voltage``,
        ``homotopy``, ``speed``, or ``failed``).

    Notes
    -----
    The order is cheapest first: (1) Newton from ``x0``; (2) continuation in the
    source voltage from a tenth of its value (the magnetic forces grow with u², so a
    weakly magnetised brake starts next to the centred guess); (3) the Newton homotopy
    from ``x0``; (4) continuation in speed: a steady state at a higher speed (where the
    falling friction characteristic is flatter, so Newton from the guess converges) is
    solved first and followed back to the wanted speed with adaptive steps.
    """
    if guess is None:
        def guess(uu, pp):
            return np.asarray(model.guess_fn(uu, pp)).ravel()
    its = 0
    r = newton(x0, u, p)
    its += r.iterations
    if r.converged:
        return r, "newton"
    # (2) source-voltage continuation
    if np.any(u != 0):
        x = guess(0.1 * u, p)
        ok = True
        for frac in np.linspace(0.1, 1.0, 10):
            rr = newton(x, frac * u, p)
            its += rr.iterations
            if not rr.converged:
                ok = False
                break
            x = rr.x
        if ok:
            return NewtonResult(rr.x, its, True, rr.residual), "voltage"
    # (3) global Newton homotopy from the start
    rh = newton_homotopy(model, x0, u, p, polish=lambda xs: newton(xs, u, p))
    its += rh.iterations
    if rh.converged:
        return NewtonResult(rh.x, its, True, rh.residual), "homotopy"
    # (4) speed continuation from a solved neighbour at a higher speed
    iv = PARAM_NAMES.index("v")
    v = float(p[iv])
    if v > 0:
        for fac in speed_factors:
            p_hi = p.copy()
            p_hi[iv] = v * fac
            r_hi = newton(guess(u, p_hi), u, p_hi)
            its += r_hi.iterations
            if not r_hi.converged:
                continue
            x, ok, k = parameter_continuation(lambda xs, pp: newton(xs, u, pp),
                                              r_hi.x, p_hi, p, ds0=0.125)
            its += k
            if ok:
                rr = newton(x, u, p)
                return NewtonResult(rr.x, its + rr.iterations, rr.converged,
                                    rr.residual), "speed"
    return NewtonResult(r.x, its, False, r.residual), "failed"


def batched_newton(F, x, U, P, *, tol: float = 1e-10, atol: float = 1e-6,
                   max_iter: int = 40, f_only=None):
    """Damped Newton on columns: ``F`` maps (X, U, P) -> (f, J stacked horizontally).

    Parameters
    ----------
    F : casadi.Function
        ``f_and_dfdx.map(m)`` (or its compiled equivalent).
    x, U, P : numpy.ndarray
        Starts (n, m), inputs and parameters (columns).
    tol, atol : float
        A column is done when ‖f‖ ≤ tol · max(‖f(x0)‖, 1) or ‖f‖ < atol.
    max_iter : int
        Iterations.
    f_only : casadi.Function, optional
        Mapped right-hand side; enables a per-column backtracking line search (residual
        must decrease), which keeps each column on its own branch next to contact folds
        instead of jumping to a spurious root.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray, numpy.ndarray)
        Solutions (n, m), converged flags (m,), and the last Jacobians (n, m·n).
    """
    n, m = x.shape
    if not isinstance(F, ca.Function):  # any column count: iterate on the active ones
        return _batched_newton_active(F, x, U, P, tol, atol, max_iter, f_only)
    res0: Any = None  # the first iteration's residuals (set in the loop)
    for _ in range(max_iter):
        fx, Jh = F(x, U, P)
        fx = np.asarray(fx)
        J = np.asarray(Jh).reshape(n, m, n).transpose(1, 0, 2)
        res = np.linalg.norm(fx, axis=0)
        if res0 is None:
            res0 = np.maximum(res, 1.0)
        done = (res <= tol * res0) | (res < atol)
        if done.all():
            break
        step = np.linalg.solve(J, fx.T[:, :, None])[:, :, 0].T
        step[:, done] = 0.0
        if f_only is None:
            x = x - step
            continue
        lam = np.ones(m)
        for _ in range(10):
            xt = x - lam * step
            rt = np.linalg.norm(np.asarray(f_only(xt, U, P)), axis=0)
            bad = ~(np.isfinite(rt) & (rt <= (1 - 1e-4 * lam) * res)) & ~done
            if not bad.any():
                break
            lam[bad] *= 0.5
        x = xt
    fx, Jh = F(x, U, P)
    res = np.linalg.norm(np.asarray(fx), axis=0)
    return x, (res <= 1e-6 * res0) | (res < 10 * atol), np.asarray(Jh)


def _batched_newton_active(F, x, U, P, tol, atol, max_iter, f_only):
    """:func:`batched_newton` evaluating only the columns not yet done (F and f_only
    accept any number of columns). Each column's iterates are those of the full
    iteration (a done column's step is zero there)."""
    n, m = x.shape
    x = np.array(x, dtype=float)
    U, P = np.asarray(U, dtype=float), np.asarray(P, dtype=float)

    def cols(a, idx):
        return a[:, idx] if a.ndim == 2 and a.shape[1] == m else a

    res0 = None
    act = np.arange(m)
    for _ in range(max_iter):
        xa, Ua, Pa = x[:, act], cols(U, act), cols(P, act)
        fx, Jh = F(xa, Ua, Pa)
        fx = np.asarray(fx)
        k = act.size
        J = np.asarray(Jh).reshape(n, k, n).transpose(1, 0, 2)
        res = np.linalg.norm(fx, axis=0)
        if res0 is None:
            res0 = np.maximum(res, 1.0)
        r0 = res0[act]
        done = (res <= tol * r0) | (res < atol)
        if done.all():
            break
        keep = ~done
        act, xa, fx, J, res = act[keep], xa[:, keep], fx[:, keep], J[keep], res[keep]
        Ua, Pa = cols(U, act), cols(P, act)
        step = np.linalg.solve(J, fx.T[:, :, None])[:, :, 0].T
        if f_only is None:
            x[:, act] = xa - step
            continue
        lam = np.ones(act.size)
        for _ in range(10):
            xt = xa - lam * step
            rt = np.linalg.norm(np.asarray(f_only(xt, Ua, Pa)), axis=0)
            bad = ~(np.isfinite(rt) & (rt <= (1 - 1e-4 * lam) * res))
            if not bad.any():
                break
            lam[bad] *= 0.5
        x[:, act] = xt
    fx, Jh = F(x, U, P)
    res = np.linalg.norm(np.asarray(fx), axis=0)
    return x, (res <= 1e-6 * res0) | (res < 10 * atol), np.asarray(Jh)


def unrolled_newton(model: SymbolicModel, n_newton: int):
    """Symbolic fixed-count Newton from the model's guess: (x_k, last relative step).

    Returns SX expressions of ``(model.u, model.p)``: the iterate after ``n_newton`` full
    Newton steps with the exact AD Jacobian, and the relative infinity norm of the last
    step (a convergence indicator for the caller).
    """
    x, u, p = model.x, model.u, model.p
    F = ca.Function("F", [x, u, p], [model.xdot, ca.jacobian(model.xdot, x)])
    xk = model.guess
    step = ca.SX(0)
    for _ in range(n_newton):
        fk, Jk = F(xk, u, p)
        dx = ca.solve(Jk, fk)
        xk = xk - dx
        step = ca.norm_inf(dx) / ca.fmax(ca.norm_inf(xk), 1e-300)
    return xk, step
