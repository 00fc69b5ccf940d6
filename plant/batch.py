"""Vectorised steady states and linearisations over many parameter points.

One casadi SX function ``(u, p) -> (x_ss, step, residual, A, B)`` runs a FIXED number of
Newton iterations, unrolled symbolically from the model's steady-state guess, and
returns the exact AD Jacobians at the result. It is mapped with ``Function.map(N)`` over
the columns of a parameter matrix, so a stability map of 40 000 points costs one call
instead of 40 000 (per-call overhead, not arithmetic, dominates the naive loop).

Only the parameter rows that vary cross the numpy/casadi boundary (the shared column is a
non-mapped input); maps of at least :data:`JIT_MIN_POINTS` points use a C-compiled copy
of the function (:mod:`plant.compiled`: compiled once, cached on disk;
``MTBCTL_COMPILE=0`` switches it off).

Points whose last Newton step is not negligible are redone with the robust per-point
solver :func:`plant.operating_point.find_steady_state` (damped Newton, voltage
continuation); points that still fail are flagged (``ok = False``, NaN results).

:func:`param_grid` packs a parameter matrix from a base :class:`~plant.params.BrakeParams`
and axes ``{name: values}``; the derived defaults (c_x, d_x when the user did not set
them) are recomputed per point with the functions of :mod:`plant.derived`, so they follow
C_rot, D, a ... exactly as :meth:`BrakeParams.c_x_eff` does. Besides the parameter
fields, the pseudo axes of :data:`PSEUDO_AXES` (``d_rot``, ``cx_ratio``) are accepted.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from plant import compiled, derived
from plant.errors import ParameterError, SteadyStateError
from plant.newton import damped_newton, solve_with_fallbacks, unrolled_newton
from plant.operating_point import find_steady_state
from plant.params import FIELD_SPECS, BrakeParams
from plant.progress import ProgressFn, report
from plant.symbolic import PARAM_NAMES, SymbolicModel, pack_params

__all__ = [
    "PSEUDO_AXES",
    "BatchResult",
    "ParamGrid",
    "batch_function",
    "batch_linearize",
    "jit_available",
    "param_grid",
    "params_at",
]

PSEUDO_AXES: dict[str, str] = {
    "d_rot": "rotational damping d_rot (N m s/rad); sets D through the damping convention",
    "cx_ratio": "ratio 2 c_x b^2 / c_rot of the double model (-); sets c_x",
}
"""Axes that are not parameter fields but set one (derived quantities)."""

_INDEX = {name: i for i, name in enumerate(PARAM_NAMES)}
STEP_TOL = 1e-9
"""Largest accepted relative size of the last unrolled Newton step."""


# --------------------------------------------------------------------------------------
# parameter grids
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ParamGrid:
    """A packed parameter matrix over a grid of axes.

    Attributes
    ----------
    P : numpy.ndarray
        Parameter matrix, shape (len(PARAM_NAMES), n_points); column k is the packed
        vector of point k.
    U : numpy.ndarray
        Input matrix, shape (1, n_points) (source voltage, V).
    axes : dict of str to numpy.ndarray
        The axis values, in the order given.
    shape : tuple of int
        Grid shape (one entry per axis, ``indexing="ij"``).
    base : BrakeParams
        The base parameter set.
    """

    P: np.ndarray
    U: np.ndarray
    axes: dict[str, np.ndarray]
    shape: tuple[int, ...]
    base: BrakeParams

    @property
    def n_points(self) -> int:
        """Number of grid points."""
        return int(self.P.shape[1])

    def column(self, name: str) -> np.ndarray:
        """Values of the packed parameter ``name`` at every point."""
        return self.P[_INDEX[name]]


def _check_axis(name: str, values: np.ndarray) -> None:
    if values.ndim != 1 or values.size == 0:
        raise ParameterError(f"axis {name!r} needs a non-empty 1-D list of values")
    if not np.all(np.isfinite(values)):
        raise ParameterError(f"axis {name!r} has non-finite values")
    if name in PSEUDO_AXES:
        if np.any(values < 0) or (name == "cx_ratio" and np.any(values <= 0)):
            raise ParameterError(
                f"axis {name!r} values must be {'positive' if name == 'cx_ratio' else '>= 0'}"
                f"; got min {values.min():g}"
            )
        return
    spec = FIELD_SPECS[name]
    bad = (values < spec.lower) | (values > spec.upper)
    if spec.lower_open:
        bad |= values == spec.lower
    if np.any(bad):
        v = values[bad][0]
        raise ParameterError(
            f"axis {name!r}: value {v:g} {spec.unit} is outside its allowed range "
            f"{spec.range_text()} ({spec.doc})"
        )


def _valid_axes_text() -> str:
    names = [n for n in FIELD_SPECS]
    return ", ".join([*names, *PSEUDO_AXES])


def param_grid(
    params: BrakeParams,
    axes: Mapping[str, Sequence[float] | np.ndarray],
    mesh: bool = True,
) -> ParamGrid:
    """Pack a parameter matrix for ``params`` with the given axes varied.

    Parameters
    ----------
    params : BrakeParams
        Base parameter set.
    axes : mapping of str to array_like
        Axis name -> values. Names are numeric parameter fields or :data:`PSEUDO_AXES`.
    mesh : bool
        True: full tensor grid (``indexing="ij"``); False: all axes have the same length
        and are zipped point by point.

    Returns
    -------
    ParamGrid

    Raises
    ------
    ParameterError
        Unknown axis names (the message lists the valid ones), bad values, unequal
        lengths with ``mesh=False``.
    """
    vals = {}
    for name, v in axes.items():
        if name not in FIELD_SPECS and name not in PSEUDO_AXES:
            raise ParameterError(
                f"unknown axis {name!r}; valid axes are: {_valid_axes_text()}"
            )
        arr = np.atleast_1d(np.asarray(v, dtype=float))
        _check_axis(name, arr)
        vals[name] = arr
    if mesh:
        grids = np.meshgrid(*vals.values(), indexing="ij") if vals else []
        shape = tuple(len(v) for v in vals.values())
        cols = {n: g.ravel() for n, g in zip(vals, grids)}
    else:
        lengths = {len(v) for v in vals.values()}
        if len(lengths) > 1:
            raise ParameterError(f"zipped axes need equal lengths, got {sorted(lengths)}")
        cols = dict(vals)
        shape = (lengths.pop() if lengths else 1,)
    n = math.prod(shape) if shape else 1
    p0 = pack_params(params)
    P = np.repeat(p0[:, None], n, axis=1)
    for name, col in cols.items():
        if name in _INDEX:
            P[_INDEX[name]] = col
    conv = params.damping_convention

    def get(name):
        return P[_INDEX[name]]

    I = derived.inertia(get("m_MG"), get("a"))
    c_rot = derived.rotational_stiffness(get("C_rot"), get("c_rot0"))
    if "d_rot" in cols:
        if "D" in cols:
            raise ParameterError("axes 'd_rot' and 'D' both set the damping; choose one")
        unit = derived.rotational_damping(1.0, c_rot, I, conv)
        P[_INDEX["D"]] = cols["d_rot"] / unit
    d_rot = derived.rotational_damping(get("D"), c_rot, I, conv)
    b = get("b")
    if "cx_ratio" in cols:
        if "c_x" in cols:
            raise ParameterError("axes 'cx_ratio' and 'c_x' both set c_x; choose one")
        P[_INDEX["c_x"]] = cols["cx_ratio"] * c_rot / (2.0 * b**2)
    elif params.c_x is None and "c_x" not in cols:
        P[_INDEX["c_x"]] = derived.lateral_stiffness(None, c_rot, b)
    if params.d_x is None and "d_x" not in cols:
        P[_INDEX["d_x"]] = derived.lateral_stiffness(None, d_rot, b)
    U = np.full((1, n), float(params.u_src))
    if "u_src" in cols:
        U[0] = cols["u_src"]
    return ParamGrid(P=P, U=U, axes=vals, shape=shape, base=params)


def params_at(grid: ParamGrid, k: int) -> BrakeParams:
    """The :class:`BrakeParams` of point ``k`` of ``grid`` (for per-point fallbacks).

    Fields that the grid varies are set; c_x, d_x stay ``None`` (derived) unless an axis
    sets them, so the result packs to the same column.
    """
    changes: dict[str, float] = {}
    for name in grid.axes:
        if name == "d_rot":
            changes["D"] = float(grid.column("D")[k])
        elif name == "cx_ratio":
            changes["c_x"] = float(grid.column("c_x")[k])
        else:
            changes[name] = float(grid.P[_INDEX[name], k])
    return grid.base.replace(**changes)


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


JIT_MIN_POINTS = 30_000
"""Maps of at least this many points use a C-compiled (JIT) batch function when a C
compiler is available; below it the casadi virtual machine is faster than compiling."""


def jit_available() -> bool:
    """True if compiled paths are on and a C compiler exists (:func:`plant.compiled.enabled`)."""
    return compiled.enabled()


@lru_cache(maxsize=64)
def _reduced(model: SymbolicModel, n_newton: int, var: tuple[int, ...], jit: bool):
    """``(u, q, p) -> outputs`` where only the parameter rows ``var`` (in ``q``) vary.

    Only the varying data cross the numpy/casadi boundary (the conversion, not the
    arithmetic, is the cost of a map). With ``jit`` the function is compiled to C
    (:func:`plant.compiled.compile_function`, cached on disk); if compiling is off or
    fails, the virtual-machine function is returned.
    """
    f = batch_function(model, n_newton)
    u = ca.SX.sym("u", model.n_inputs)
    p = ca.SX.sym("p", len(PARAM_NAMES))
    q = ca.SX.sym("q", len(var))
    rows = [q[var.index(i)] if i in var else p[i] for i in range(len(PARAM_NAMES))]
    outs = list(f(u, ca.vertcat(*rows)))
    g = ca.Function("batch_q", [u, q, p], outs)
    return compiled.compile_function(g, "batch", ("-O2",)) if jit else g


@lru_cache(maxsize=64)
def _mapped(model: SymbolicModel, n_newton: int, n: int, var: tuple[int, ...],
            jit: bool) -> ca.Function:
    """Map of :func:`_reduced` over ``n`` points with the shared column ``p``."""
    return _reduced(model, n_newton, var, jit).map("batch_map", "serial", n, [2], [])


@dataclass(frozen=True)
class BatchResult:
    """Steady states and linearisations at many points.

    Attributes
    ----------
    x : numpy.ndarray
        Steady states, shape (n_points, n_states).
    A : numpy.ndarray
        System matrices, shape (n_points, n_states, n_states).
    B : numpy.ndarray
        Input matrices, shape (n_points, n_states, n_inputs).
    step : numpy.ndarray
        Relative size of the last Newton step per point (0 for redone points).
    ok : numpy.ndarray of bool
        True where a steady state was found.
    redone : numpy.ndarray of bool
        True where the per-point solver was used.
    """

    x: np.ndarray
    A: np.ndarray
    B: np.ndarray
    step: np.ndarray
    ok: np.ndarray
    redone: np.ndarray

    @property
    def n_points(self) -> int:
        """Number of points."""
        return int(self.x.shape[0])

    def eigenvalues(self) -> np.ndarray:
        """Stacked eigenvalues, shape (n_points, n_states) (NaN where not ok)."""
        A = np.where(self.ok[:, None, None], self.A, 0.0)
        lam = np.linalg.eigvals(A)
        lam[~self.ok] = np.nan
        return lam


def batch_linearize(
    model: SymbolicModel,
    P: np.ndarray,
    U: np.ndarray | float | None = None,
    *,
    n_newton: int = 8,
    chunk: int = 20_000,
    grid: ParamGrid | None = None,
    fallback: bool = True,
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
        Inputs (1, n_points) or a scalar; default the grid's (or ``P``'s column of
        ``u_src``).
    n_newton : int
        Unrolled Newton iterations.
    chunk : int
        Points per mapped call (memory bound).
    grid : ParamGrid, optional
        The grid ``P`` came from; needed for the per-point fallback with the exact
        :class:`BrakeParams` of a point.
    fallback : bool
        Redo non-converged points with :func:`find_steady_state`.
    progress : ProgressFn, optional
        ``progress(done, total, label)`` with the points finished after each chunk
        (:mod:`plant.progress`).

    Returns
    -------
    BatchResult
    """
    P = np.asarray(P, dtype=float)
    if P.ndim != 2 or P.shape[0] != len(PARAM_NAMES):
        raise ParameterError(
            f"parameter matrix has shape {P.shape}; expected ({len(PARAM_NAMES)}, n_points)"
        )
    n_pts = P.shape[1]
    if U is None:
        U = grid.U if grid is not None else P[_INDEX["u_src"]][None, :]
    U = np.broadcast_to(np.asarray(U, dtype=float).reshape(1, -1), (1, n_pts))
    n = model.n_states
    m = model.n_inputs
    chunk = max(1, min(chunk, n_pts))
    var = tuple(int(i) for i in np.flatnonzero(np.any(P != P[:, :1], axis=1)))
    p_shared = P[:, 0].copy()
    jit = n_pts >= JIT_MIN_POINTS and jit_available()
    fmap = _mapped(model, n_newton, chunk, var, jit)
    Pq = P[list(var), :] if var else np.zeros((0, n_pts))
    xs = np.empty((n_pts, n))
    As = np.empty((n_pts, n * n))
    Bs = np.empty((n_pts, n * m))
    steps = np.empty(n_pts)
    for start in range(0, n_pts, chunk):
        stop = min(start + chunk, n_pts)
        k = stop - start
        Pc, Uc = Pq[:, start:stop], U[:, start:stop]
        if k < chunk:  # pad the last chunk with its last column
            Pc = np.hstack([Pc, np.repeat(Pc[:, -1:], chunk - k, axis=1)])
            Uc = np.hstack([Uc, np.repeat(Uc[:, -1:], chunk - k, axis=1)])
        x, st, _res, A, B = fmap(Uc, Pc, p_shared)
        xs[start:stop] = np.asarray(x)[:, :k].T
        steps[start:stop] = np.asarray(st).ravel()[:k]
        As[start:stop] = np.asarray(A)[:, :k].T
        Bs[start:stop] = np.asarray(B)[:, :k].T
        report(progress, stop, n_pts, f"{stop} of {n_pts} points")
    ok = np.isfinite(steps) & (steps <= STEP_TOL) & np.all(np.isfinite(As), axis=1)
    redone = np.zeros(n_pts, dtype=bool)
    if fallback and not np.all(ok):
        for k in np.flatnonzero(~ok):
            res = _per_point(model, P[:, k], U[:, k], grid, k)
            if res is None:
                continue
            xs[k], As[k], Bs[k] = res
            ok[k] = True
            redone[k] = True
            steps[k] = 0.0
    xs[~ok] = np.nan
    As[~ok] = np.nan
    Bs[~ok] = np.nan
    return BatchResult(
        x=xs, A=As.reshape(n_pts, n, n), B=Bs.reshape(n_pts, n, m), step=steps, ok=ok,
        redone=redone,
    )


def _per_point(model, p, u, grid, k):
    """Robust per-point steady state and Jacobians, or None."""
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
    return x, A.ravel(), B.ravel()


def _solve_packed(model, p, u):
    """The operating-point solver chain (:func:`plant.newton.solve_with_fallbacks`) on a
    packed parameter vector."""
    x0 = np.asarray(model.guess_fn(u, p)).ravel()
    r, _ = solve_with_fallbacks(model, x0, np.atleast_1d(u), p,
                                lambda xs, uu, pp: damped_newton(model, xs, uu, pp))
    if not r.converged:
        raise SteadyStateError("no steady state found")
    return r.x
