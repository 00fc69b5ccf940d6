"""Vectorised steady states and linearisations over many parameter points.

One casadi SX function ``(u, p) -> (x_ss, step, residual, A, B)`` runs a FIXED number of
Newton iterations, unrolled symbolically from the model's steady-state guess, and
returns the exact AD Jacobians at the result (:func:`batch_function`). It is mapped with
``Function.map(N)`` over the columns of a parameter matrix, so a stability map of 40 000
points costs one call instead of 40 000 (per-call overhead, not arithmetic, dominates
the naive loop). :func:`batch_linearize` is the one batched lineariser of the suite;
stability maps, borders, root loci (:mod:`plant.sweep`), the study prefill and the
sign-pattern maps of the multi-magnet models (:mod:`plant.pattern_map`) all call it.

- Only the parameter rows that vary cross the numpy/casadi boundary (the shared column
  is a non-mapped input).
- With ``patterns`` the diagonal blocks of T A T^T per sign pattern
  (:func:`plant.symmetry.symmetry_transform`) are computed inside the casadi function, and
  ``full=False`` leaves out the n^2 numbers per point of the full matrices.
- Maps of at least :data:`JIT_MIN_POINTS` points (or any map with ``jit=True``) use a
  C-compiled copy of the function (:mod:`plant.compiled`: compiled once, cached on disk;
  ``MTBCTL_COMPILE=0`` switches it off).
- ``threads > 1`` evaluates the chunks in a thread pool (casadi releases the GIL while
  it evaluates).

A point is accepted when the relative size of the last unrolled Newton step is at most
:data:`STEP_TOL` and every result is finite. The other points are redone with the robust
per-point solver (:func:`plant.operating_point.find_steady_state` when the
:class:`~plant.grid.ParamGrid` is known, else the operating-point solver chain of
:func:`plant.newton.solve_with_fallbacks`); points that still fail are flagged
(``ok = False``, NaN results).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import nullcontext
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from plant import compiled
from plant.errors import ParameterError, SteadyStateError
from plant.grid import ParamGrid, params_at
from plant.newton import damped_newton, solve_with_fallbacks, unrolled_newton
from plant.operating_point import find_steady_state
from plant.progress import ProgressFn, report
from plant.symbolic import PARAM_NAMES, SymbolicModel
from plant.symmetry import symmetry_transform

__all__ = [
    "JIT_MIN_POINTS",
    "STEP_TOL",
    "BatchResult",
    "batch_function",
    "batch_linearize",
    "jit_available",
]

STEP_TOL = 1e-9
"""Largest accepted relative size of the last unrolled Newton step."""

JIT_MIN_POINTS = 30_000
"""Maps of at least this many points use a C-compiled (JIT) batch function when a C
compiler is available; below it the casadi virtual machine is faster than compiling."""

_U_SRC = PARAM_NAMES.index("u_src")
_Patterns = tuple[tuple[str, tuple[float, ...]], ...]


# --------------------------------------------------------------------------------------
# the batch function
# --------------------------------------------------------------------------------------
@lru_cache(maxsize=32)
def _batch_function_cached(model: SymbolicModel, n_newton: int) -> ca.Function:
    x, u, p = model.x, model.u, model.p
    n = model.n_states
    xk, step = unrolled_newton(model, n_newton)
    fk = ca.Function("f", [x, u, p], [model.xdot])(xk, u, p)
    jac = ca.Function("jac_AB", [x, u, p], [ca.jacobian(model.xdot, x), ca.jacobian(model.xdot, u)])
    A, B = jac(xk, u, p)
    return ca.Function(
        "batch_" + model.name.replace("-", "_"),
        [u, p],
        [xk, step, ca.norm_inf(fk), ca.reshape(A.T, n * n, 1), ca.reshape(B.T, -1, 1)],
        ["u", "p"],
        ["x", "step", "residual", "A", "B"],
    )


def batch_function(model: SymbolicModel, n_newton: int = 8) -> ca.Function:
    """The SX function ``(u, p) -> (x, step, residual, A, B)`` of ``model``.

    ``x`` is the steady state after ``n_newton`` full Newton steps from the model's
    guess, ``step`` the relative infinity norm of the last step, ``residual`` the
    infinity norm of f at ``x``, ``A`` and ``B`` the AD Jacobians flattened row by row.
    Cached per model and ``n_newton``.
    """
    if n_newton < 1:
        raise ValueError(f"n_newton must be >= 1, got {n_newton}")
    return _batch_function_cached(model, int(n_newton))


def jit_available() -> bool:
    """True if compiled paths are on and a C compiler exists (:func:`plant.compiled.enabled`)."""
    return compiled.enabled()


def _transform(model: SymbolicModel, patterns: _Patterns) -> np.ndarray:
    """The orthogonal symmetry transform T of ``patterns`` (rows: pattern coordinates)."""
    return symmetry_transform(model.magnet_states, dict(patterns), model.n_states)


def _pattern_blocks(Jq, n_pat: int, mm: int) -> list:
    """The ``n_pat`` diagonal (mm x mm) blocks of the transformed matrix ``Jq``."""
    return [Jq[k * mm:(k + 1) * mm, k * mm:(k + 1) * mm] for k in range(n_pat)]


@lru_cache(maxsize=64)
def _reduced(model: SymbolicModel, n_newton: int, var: tuple[int, ...], full: bool,
             patterns: _Patterns | None, jit: bool) -> ca.Function:
    """``(u, q, p) -> (x, step, residual[, A, B][, blocks])`` where only the parameter
    rows ``var`` (in ``q``) vary.

    Only the varying data cross the numpy/casadi boundary (the conversion, not the
    arithmetic, is the cost of a map), and only the requested outputs enter the function
    (SX graphs keep what the outputs need). With ``jit`` the function is compiled to C
    (:func:`plant.compiled.compile_function`, cached on disk); if compiling is off or
    fails, the virtual-machine function is returned.
    """
    u = ca.SX.sym("u", model.n_inputs)
    p = ca.SX.sym("p", len(PARAM_NAMES))
    q = ca.SX.sym("q", len(var))
    rows = [q[var.index(i)] if i in var else p[i] for i in range(len(PARAM_NAMES))]
    xk, step, res, a_rows, b_rows = batch_function(model, n_newton)(u, ca.vertcat(*rows))
    outs = [xk, step, res]
    if full:
        outs += [a_rows, b_rows]
    if patterns is not None:
        ns = model.n_states
        Jk = ca.reshape(a_rows, ns, ns).T  # a_rows is A flattened row by row
        T = ca.DM(_transform(model, patterns))
        blocks = _pattern_blocks(T @ Jk @ T.T, len(patterns), len(model.magnet_states[0]))
        outs.append(ca.vertcat(*[ca.reshape(b.T, -1, 1) for b in blocks]))  # row by row
    g = ca.Function("batch_q", [u, q, p], outs)
    return compiled.compile_function(g, "batch", ("-O2",)) if jit else g


@lru_cache(maxsize=64)
def _mapped(model: SymbolicModel, n_newton: int, n: int, var: tuple[int, ...], full: bool,
            patterns: _Patterns | None, jit: bool) -> ca.Function:
    """Map of :func:`_reduced` over ``n`` points with the shared column ``p``."""
    return _reduced(model, n_newton, var, full, patterns, jit).map(
        "batch_map", "serial", n, [2], [])


# --------------------------------------------------------------------------------------
# results
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BatchResult:
    """Steady states and linearisations at many points.

    Attributes
    ----------
    x : numpy.ndarray
        Steady states, shape (n_points, n_states) (NaN where not ok).
    step : numpy.ndarray
        Relative size of the last Newton step per point (0 for redone points).
    residual : numpy.ndarray
        Infinity norm of f at ``x`` per point.
    ok : numpy.ndarray of bool
        True where a steady state was found.
    redone : numpy.ndarray of bool
        True where the per-point solver was used.
    A : numpy.ndarray or None
        System matrices, shape (n_points, n_states, n_states); None with ``full=False``.
    B : numpy.ndarray or None
        Input matrices, shape (n_points, n_states, n_inputs); None with ``full=False``.
    blocks : numpy.ndarray or None
        Per-pattern blocks (diagonal blocks of T A T^T), shape (n_points, n_patterns,
        m, m) with m states per magnet, in the order of ``patterns``; None without
        ``patterns``.
    patterns : tuple of str
        Names of the patterns of ``blocks`` (empty without them).
    """

    x: np.ndarray
    step: np.ndarray
    residual: np.ndarray
    ok: np.ndarray
    redone: np.ndarray
    A: np.ndarray | None = None
    B: np.ndarray | None = None
    blocks: np.ndarray | None = None
    patterns: tuple[str, ...] = ()

    @property
    def n_points(self) -> int:
        """Number of points."""
        return int(self.x.shape[0])

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)``; raises ValueError if the batch was run with ``full=False``."""
        if self.A is None or self.B is None:
            raise ValueError("this batch result has no full matrices (full=False)")
        return self.A, self.B

    def eigenvalues(self) -> np.ndarray:
        """Stacked eigenvalues of A, shape (n_points, n_states) (NaN where not ok)."""
        A = np.where(self.ok[:, None, None], self.matrices()[0], 0.0)
        lam = np.linalg.eigvals(A)
        lam[~self.ok] = np.nan
        return lam


# --------------------------------------------------------------------------------------
# the lineariser
# --------------------------------------------------------------------------------------
def _patterns_key(model: SymbolicModel,
                  patterns: Mapping[str, Sequence[float]] | None) -> _Patterns | None:
    if patterns is None:
        return None
    if not model.magnet_states:
        raise ParameterError(f"model {model.name!r} has no magnet states for sign patterns")
    key = tuple((str(k), tuple(float(s) for s in v)) for k, v in patterns.items())
    if not key:
        raise ParameterError("patterns: give at least one sign pattern")
    return key


def batch_linearize(
    model: SymbolicModel,
    P: np.ndarray,
    U: np.ndarray | float | None = None,
    *,
    n_newton: int = 8,
    chunk: int = 20_000,
    grid: ParamGrid | None = None,
    fallback: bool = True,
    patterns: Mapping[str, Sequence[float]] | None = None,
    full: bool = True,
    jit: bool | None = None,
    threads: int = 1,
    progress: ProgressFn | None = None,
) -> BatchResult:
    """Steady state and linearisation of ``model`` at every column of ``P``.

    Parameters
    ----------
    model : SymbolicModel
        The model.
    P : numpy.ndarray
        Parameter matrix (len(PARAM_NAMES), n_points), e.g. ``param_grid(...).P``.
    U : array or float, optional
        Inputs (1, n_points) or a scalar (V); default the grid's (or ``P``'s row of
        ``u_src``).
    n_newton : int
        Unrolled Newton iterations (8 converge to round-off for the one- and two-magnet
        models, 6 for the four-magnet lever models over 1-150 km/h).
    chunk : int
        Points per mapped call (memory bound).
    grid : ParamGrid, optional
        The grid ``P`` came from; needed for the per-point fallback with the exact
        :class:`BrakeParams` of a point.
    fallback : bool
        Redo non-converged points with the per-point solver.
    patterns : mapping of str to sign vector, optional
        Sign patterns of a multi-magnet model (e.g. :func:`plant.eigen.sign_patterns`);
        their blocks of T A T^T are returned as ``BatchResult.blocks``.
    full : bool
        Return the full matrices A and B (``False`` needs ``patterns``).
    jit : bool, optional
        Compile the function to C; default (None) for maps of at least
        :data:`JIT_MIN_POINTS` points when a compiler is available.
    threads : int
        Threads evaluating the chunks (1 = serial); the chunks are then at most
        ``ceil(n_points / threads)`` points.
    progress : ProgressFn, optional
        ``progress(done, total, label)`` with the points finished after each chunk
        (:mod:`plant.progress`).

    Returns
    -------
    BatchResult

    Raises
    ------
    ParameterError
        Wrong shape of ``P``; ``patterns`` on a model without magnet states.
    ValueError
        ``full=False`` without ``patterns``; ``n_newton``, ``chunk`` or ``threads`` < 1.
    """
    P = np.asarray(P, dtype=float)
    if P.ndim != 2 or P.shape[0] != len(PARAM_NAMES):
        raise ParameterError(
            f"parameter matrix has shape {P.shape}; expected ({len(PARAM_NAMES)}, n_points)"
        )
    if not full and patterns is None:
        raise ValueError("batch_linearize: full=False needs patterns (nothing to return)")
    if chunk < 1 or threads < 1:
        raise ValueError(f"chunk and threads must be >= 1, got {chunk} and {threads}")
    pkey = _patterns_key(model, patterns)
    n_pts = P.shape[1]
    if U is None:
        U = grid.U if grid is not None else P[_U_SRC][None, :]
    U = np.broadcast_to(np.asarray(U, dtype=float).reshape(1, -1), (1, n_pts))
    n, m = model.n_states, model.n_inputs
    chunk = max(1, min(chunk, -(-n_pts // threads)))
    var = tuple(int(i) for i in np.flatnonzero(np.any(P != P[:, :1], axis=1)))
    p_shared = P[:, 0].copy()
    use_jit = (n_pts >= JIT_MIN_POINTS if jit is None else jit) and jit_available()
    fmap = _mapped(model, n_newton, chunk, var, full, pkey, use_jit)
    Pq = P[list(var), :] if var else np.zeros((0, n_pts))
    xs = np.empty((n_pts, n))
    steps = np.empty(n_pts)
    res = np.empty(n_pts)
    As = np.empty((n_pts, n * n)) if full else None
    Bs = np.empty((n_pts, n * m)) if full else None
    n_pat = len(pkey) if pkey is not None else 0
    mm = len(model.magnet_states[0]) if pkey is not None else 0
    Qs = np.empty((n_pts, n_pat * mm * mm)) if pkey is not None else None
    arrays = [a for a in (As, Bs, Qs) if a is not None]

    def run(start: int) -> int:
        stop = min(start + chunk, n_pts)
        k = stop - start
        Pc, Uc = Pq[:, start:stop], U[:, start:stop]
        if k < chunk:  # pad the last chunk with its last column
            Pc = np.hstack([Pc, np.repeat(Pc[:, -1:], chunk - k, axis=1)])
            Uc = np.hstack([Uc, np.repeat(Uc[:, -1:], chunk - k, axis=1)])
        x, st, r, *rest = fmap(Uc, Pc, p_shared)
        xs[start:stop] = np.asarray(x)[:, :k].T
        steps[start:stop] = np.asarray(st).ravel()[:k]
        res[start:stop] = np.asarray(r).ravel()[:k]
        for dst, src in zip(arrays, rest, strict=True):
            dst[start:stop] = np.asarray(src)[:, :k].T
        return stop

    starts = range(0, n_pts, chunk)
    with ThreadPoolExecutor(min(threads, len(starts))) if threads > 1 else nullcontext() as ex:
        # results come in chunk order, so `stop` points are finished
        for stop in ex.map(run, starts) if ex is not None else map(run, starts):
            report(progress, stop, n_pts, f"{stop} of {n_pts} points")
    ok = np.isfinite(steps) & (steps <= STEP_TOL)
    for a in arrays:
        ok &= np.all(np.isfinite(a), axis=1)
    redone = np.zeros(n_pts, dtype=bool)
    if fallback and not np.all(ok):
        T = _transform(model, pkey) if pkey is not None else None
        for k in np.flatnonzero(~ok):
            point = _per_point(model, P[:, k], U[:, k], grid, int(k))
            if point is None:
                continue
            xs[k], A_k, B_k, res[k] = point
            if As is not None and Bs is not None:
                As[k], Bs[k] = A_k.ravel(), B_k.ravel()
            if Qs is not None and T is not None:
                Qs[k] = np.concatenate(
                    [b.ravel() for b in _pattern_blocks(T @ A_k @ T.T, n_pat, mm)])
            ok[k] = redone[k] = True
            steps[k] = 0.0
    for a in (xs, *arrays):
        a[~ok] = np.nan
    return BatchResult(
        x=xs, step=steps, residual=res, ok=ok, redone=redone,
        A=As.reshape(n_pts, n, n) if As is not None else None,
        B=Bs.reshape(n_pts, n, m) if Bs is not None else None,
        blocks=Qs.reshape(n_pts, n_pat, mm, mm) if Qs is not None else None,
        patterns=tuple(k for k, _ in pkey) if pkey is not None else (),
    )


def _per_point(model: SymbolicModel, p: np.ndarray, u: np.ndarray, grid: ParamGrid | None,
               k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float] | None:
    """Robust per-point steady state, Jacobians and residual, or None."""
    try:
        if grid is not None:
            params = params_at(grid, k)
            op = find_steady_state(model, params, u=u)
            x, pp = op.x, op.p
        else:
            x = _solve_packed(model, p, u)
            pp = p
    except (SteadyStateError, ParameterError):
        return None
    A, B = (np.asarray(v, dtype=float) for v in model.jacobians(x, u, pp)[:2])
    residual = float(np.abs(np.asarray(model.f(x, u, pp), dtype=float)).max())
    return x, A, B, residual


def _solve_packed(model: SymbolicModel, p: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The operating-point solver chain (:func:`plant.newton.solve_with_fallbacks`) on a
    packed parameter vector."""
    x0 = np.asarray(model.guess_fn(u, p)).ravel()
    r, _ = solve_with_fallbacks(model, x0, np.atleast_1d(u), p,
                                lambda xs, uu, pp: damped_newton(model, xs, uu, pp))
    if not r.converged:
        raise SteadyStateError("no steady state found")
    return r.x
