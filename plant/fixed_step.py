"""Fixed-step integration of N plants at once on compiled model functions.

:class:`BatchedStep` advances N copies of a :class:`~plant.symbolic.SymbolicModel`
(one state, input and parameter row each) over a fixed control period ``dt`` with the
inputs held (zero-order hold) — the step of a gymnasium environment, of a sampled
controller and of the four-magnet braking run (:func:`integrate`, where inputs and
parameters follow schedules). Two schemes:

- ``"trapezoidal"`` (default): the implicit trapezoidal rule, second order, A-stable,
  and without numerical damping of lightly damped modes (|R(iω h)| = 1), so growth
  rates of the 5–60 Hz frame modes are not biased. Each step solves
  z − x − h/2 (f(x) + f(z)) = 0 by a simplified Newton iteration with the iteration
  matrix W = I − h/2 J kept (as its inverse) until the iteration converges slowly; J is
  a forward-difference Jacobian from one batched call of the compiled right-hand side
  (the matrix only sets how fast Newton converges; the residual, hence the solution,
  uses the exact f). The stiff contact modes of the frame (|λ| up to
  ≈ 7e4 s⁻¹) are then no step-size limit: h is set by the accuracy of the slow modes.
- ``"rk4"``: classical explicit Runge–Kutta, for models without stiff states (the lever
  models: |λ h| ≤ 0.2 at h = 1 ms).

Everything per plant is independent (every decision — Newton iterations, Jacobian
refresh — is taken per row), and every compiled call evaluates row k exactly as a
single call would, so stepping N plants together equals N single steps bit for bit.
The right-hand side, Jacobian and outputs are the model's own casadi expressions,
compiled once (:mod:`plant.compiled`; without a compiler the casadi virtual machine
evaluates them, with the same numbers to round-off).

The choice of the scheme and of h for the frame is documented with its measurements in
docs/frame.md ("Speed").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from plant import compiled
from plant.errors import ModelError, ParameterError
from plant.symbolic import SymbolicModel

__all__ = ["METHODS", "BatchedStep", "ModelKernels", "StepStats", "kernels"]

METHODS = ("trapezoidal", "rk4")
"""Available fixed-step schemes."""


class ModelKernels:
    """Row-wise evaluation of f, df/dx and the outputs of one model on (N, ·) arrays.

    Uses compiled libraries (:func:`plant.compiled.model_library`; one C loop per call;
    the right-hand side is the one of the fixed-step library) or, without them, the
    casadi functions of the model.
    """

    def __init__(self, model: SymbolicModel) -> None:
        self.model = model
        self.n_x, self.n_u = model.n_states, model.n_inputs
        self.n_p = int(model.p.numel())
        self.n_y = len(model.outputs)
        self._f = self._jac = self._h = None
        self._lib: dict[str, compiled.Library | None] = {}
        sp = ca.jacobian(model.xdot, model.x).sparsity()
        self._jac_rows = np.asarray(sp.get_triplet()[0], dtype=np.intp)
        self._jac_cols = np.asarray(sp.get_triplet()[1], dtype=np.intp)
        self.jac_nnz = sp.nnz()

    def _raw(self, part: str):
        if part not in self._lib:
            self._lib[part] = compiled.model_library(self.model, part)
        lib = self._lib[part]
        return None if lib is None else lib.raw(lib.names[0])

    @property
    def compiled(self) -> bool:
        """True if the right-hand side runs compiled."""
        return _calls(self.model).compiled

    def f(self, X: np.ndarray, U: np.ndarray, P: np.ndarray, out: np.ndarray) -> None:
        """``out[k] = f(X[k], U[k], P[k])`` (U, P may be 1-D: shared by all rows)."""
        _calls(self.model)("rhs_only", [X, U, P], [out])

    def h(self, X: np.ndarray, U: np.ndarray, P: np.ndarray) -> np.ndarray:
        """All outputs, (N, n_y)."""
        out = np.empty((X.shape[0], self.n_y))
        raw = self._raw("h")
        if raw is not None:
            raw.bind_batch([X, U, P], [out])()
        else:
            self._vm(self.model.h, X, U, P, out)
        return out

    def jac_fd(self, X: np.ndarray, U: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Forward-difference Jacobians df/dx, (N, n_x, n_x), from one batched f call.

        For iteration matrices (they set the convergence speed of a Newton iteration,
        not its solution): n_x + 1 right-hand sides per row cost about twice the
        compiled AD Jacobian and need no compile of the (large) Jacobian code.
        """
        n, nx = X.shape
        d = 1.5e-8 * (np.abs(X) + 1e-6)  # (N, n_x)
        stack = np.repeat(X[:, None, :], nx + 1, axis=1)  # row 0 unperturbed
        idx = np.arange(nx)
        stack[:, idx + 1, idx] += d
        stack = np.ascontiguousarray(stack.reshape(n * (nx + 1), nx))
        U2 = U if U.ndim == 1 else np.ascontiguousarray(np.repeat(U, nx + 1, axis=0))
        P2 = P if P.ndim == 1 else np.ascontiguousarray(np.repeat(P, nx + 1, axis=0))
        out = np.empty_like(stack)
        self.f(stack, U2, P2, out)
        out = out.reshape(n, nx + 1, nx)
        # J[:, i, j] = (f_i(x + d_j e_j) - f_i(x)) / d_j
        return ((out[:, 1:, :] - out[:, :1, :]) / d[:, :, None]).transpose(0, 2, 1)

    def jac(self, X: np.ndarray, U: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Dense exact (AD) Jacobians df/dx, (N, n_x, n_x)."""
        n = X.shape[0]
        nz = np.empty((n, self.jac_nnz))
        raw = self._raw("jac")
        if raw is not None:
            raw.bind_batch([X, U, P], [nz])()
        else:
            fj = self.model.f_and_dfdx
            for k in range(n):
                J = fj(X[k], U[k] if U.ndim == 2 else U, P[k] if P.ndim == 2 else P)[1]
                nz[k] = J.nonzeros()
        out = np.zeros((n, self.n_x, self.n_x))
        out[:, self._jac_rows, self._jac_cols] = nz
        return out

    @staticmethod
    def _vm(fn: ca.Function, X, U, P, out) -> None:
        n = X.shape[0]
        Ut = U.T if U.ndim == 2 else U[:, None]
        Pt = P.T if P.ndim == 2 else P[:, None]
        fm = fn.map(n) if n > 1 else fn
        out[...] = np.asarray(fm(X.T, Ut, Pt)).T.reshape(out.shape)


_KERNELS: dict[int, tuple[SymbolicModel, ModelKernels]] = {}


def kernels(model: SymbolicModel) -> ModelKernels:
    """The (per-process cached) :class:`ModelKernels` of ``model``."""
    hit = _KERNELS.get(id(model))
    if hit is None or hit[0] is not model:
        hit = (model, ModelKernels(model))
        _KERNELS[id(model)] = hit
    return hit[1]


@dataclass
class StepStats:
    """Work counters of a :class:`BatchedStep` (summed over rows).

    Attributes
    ----------
    steps : int
        Substeps taken (per row, summed).
    f_evals : int
        Right-hand-side evaluations.
    jac_evals : int
        Jacobian evaluations (each with an inverse of W).
    newton_failures : int
        Substeps whose Newton iteration did not converge with the old matrix.
    """

    steps: int = 0
    f_evals: int = 0
    jac_evals: int = 0
    newton_failures: int = 0


def _step_functions(model: SymbolicModel) -> list[ca.Function]:
    """The compiled substeps: trapezoidal with 2 and 6 simplified-Newton corrections, RK4.

    ``trap<K>(x, fx, W, u, p, c) -> (z, fz, err)``: one trapezoidal substep from ``x``
    (with ``fx = f(x)``) to ``z`` (and ``fz = f(z)``); ``W`` is the inverse of the
    iteration matrix I − h/2 J flattened row by row, ``u, p`` the inputs and parameters
    at the substep's end, ``c = (h, rtol, atol)``; ``err`` estimates the weighted
    max-norm of the error left after the last correction (≤ 1: converged).
    ``rk4(x, ua, ub, pa, pb, c) -> z``.
    """
    nx, nu, npar = model.n_states, model.n_inputs, int(model.p.numel())
    f = ca.Function("rhs", [model.x, model.u, model.p], [model.xdot])
    x = ca.MX.sym("x", nx)
    fx = ca.MX.sym("fx", nx)
    wv = ca.MX.sym("W", nx * nx)
    ua, ub = ca.MX.sym("ua", nu), ca.MX.sym("u", nu)
    pa, pb = ca.MX.sym("pa", npar), ca.MX.sym("p", npar)
    c = ca.MX.sym("c", 3)
    h, rtol, atol = c[0], c[1], c[2]
    # W r as straight-line code (casadi's sparse mtimes loops over index arrays)
    w_s, r_s = ca.SX.sym("W", nx * nx), ca.SX.sym("r", nx)
    matvec = ca.Function("matvec", [w_s, r_s], [ca.mtimes(ca.reshape(w_s, nx, nx).T, r_s)])
    out = []
    for k in (2, 6):
        base = x + 0.5 * h * fx
        z = x + h * fx  # explicit Euler predictor
        norms = []
        for _ in range(k):
            r = z - base - 0.5 * h * f(z, ub, pb)
            dz = matvec(wv, r)
            z = z - dz
            norms.append(ca.mmax(ca.fabs(dz) / (atol + rtol * ca.fabs(z))))
        # error left after the last correction: rate theta of the (linearly convergent)
        # simplified Newton iteration times the last correction (Hairer & Wanner IV.8)
        theta = norms[-1] / ca.fmax(norms[-2], 1e-300)
        # (a rate near or above 1 with tiny corrections is round-off: 10x the correction)
        err = norms[-1] * ca.if_else(theta < 0.9, theta / (1 - theta), 10.0)
        out.append(ca.Function(f"trap{k}", [x, fx, wv, ub, pb, c], [z, f(z, ub, pb), err]))
    um, pm = 0.5 * (ua + ub), 0.5 * (pa + pb)
    k1 = f(x, ua, pa)
    k2 = f(x + 0.5 * h * k1, um, pm)
    k3 = f(x + 0.5 * h * k2, um, pm)
    k4 = f(x + h * k3, ub, pb)
    out.append(ca.Function("rk4", [x, ua, ub, pa, pb, c],
                           [x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)]))
    out.append(ca.Function("rhs_only", [x, ub, pb], [f(x, ub, pb)]))
    return out


class _Calls:
    """Row-wise calls of the step functions, compiled (cached binds) or on the VM."""

    def __init__(self, model: SymbolicModel) -> None:
        self.fns = {fn.name(): fn for fn in _step_functions(model)}
        self.lib = compiled.model_library(model, "fixed_step", list(self.fns.values()))
        self._raw = {}
        self._binds: dict[tuple, Callable[[], None]] = {}

    @property
    def compiled(self) -> bool:
        return self.lib is not None

    def __call__(self, name: str, inputs: Sequence[np.ndarray],
                 outputs: Sequence[np.ndarray]) -> None:
        if self.lib is None:
            fn = self.fns[name]
            n = outputs[0].shape[0]
            fm = fn.map(n) if n > 1 else fn
            args = [a.reshape(a.shape[0], -1).T if a.ndim >= 2 else a[:, None]
                    for a in inputs]
            res = fm(*args)
            res = res if isinstance(res, (list, tuple)) else [res]
            for o, r in zip(outputs, res, strict=True):
                o[...] = np.asarray(r).T.reshape(o.shape)
            return
        key = (name, *(id(a) for a in inputs), *(id(a) for a in outputs))
        call = self._binds.get(key)
        if call is None:
            if name not in self._raw:
                self._raw[name] = self.lib.raw(name)
            call = self._raw[name].bind_batch(list(inputs), list(outputs))
            if len(self._binds) > 64:
                self._binds.clear()
            self._binds[key] = call
        call()


_CALLS: dict[int, tuple[SymbolicModel, _Calls]] = {}


def _calls(model: SymbolicModel) -> _Calls:
    hit = _CALLS.get(id(model))
    if hit is None or hit[0] is not model:
        hit = (model, _Calls(model))
        _CALLS[id(model)] = hit
    return hit[1]


class BatchedStep:
    """N plants advanced together by a fixed-step scheme.

    Parameters
    ----------
    model : SymbolicModel
        The plant.
    dt : float
        Control period (s): one :meth:`step` call advances every plant by ``dt``.
    h : float, optional
        Largest substep (s); ``dt`` is split into ``ceil(dt / h)`` equal substeps
        (default: one substep per period).
    method : {"trapezoidal", "rk4"}
        Scheme (module docstring).
    rtol, atol : float
        Tolerance of the Newton iteration: the error left after the last correction
        (last correction times the observed contraction rate θ/(1 − θ)) in the max-norm
        weighted by ``1 / (atol + rtol |x|)`` must be ≤ 1; ``"trapezoidal"`` only.

    Notes
    -----
    The state is kept by the caller: :meth:`step` maps ``(x, u, p)`` to the state one
    control period later. The Newton iteration matrix of every row is kept between calls
    and refreshed (forward-difference Jacobian of the compiled f) when a row's iteration
    has not converged after two corrections; that substep is then redone from the
    predictor with six corrections. :meth:`reset_rows` drops the matrices of rows whose
    state jumps (an environment reset); it only changes how fast Newton converges.

    Examples
    --------
    Four frames, 2 ms control period, the inputs per frame::

        stepper = BatchedStep(model, dt=2e-3, h=1e-4)
        X = np.tile(op.x, (4, 1)); U = np.tile(op.u, (4, 1)); P = np.tile(op.p, (4, 1))
        X = stepper.step(X, U, P)          # (4, n_x), 2 ms later
        Y = stepper.outputs(X, U, P)       # (4, n_y), all model outputs
    """

    def __init__(self, model: SymbolicModel, dt: float, h: float | None = None, *,
                 method: str = "trapezoidal", rtol: float = 1e-6, atol: float = 1e-9
                 ) -> None:
        if method not in METHODS:
            raise ModelError(f"fixed-step method {method!r} is unknown; expected one of "
                             f"{', '.join(METHODS)}")
        if not dt > 0 or (h is not None and not h > 0):
            raise ParameterError(f"need dt > 0 and h > 0 (got dt={dt}, h={h})")
        if not (0 < rtol < 1 and atol > 0):
            raise ParameterError(f"need 0 < rtol < 1 and atol > 0 (got {rtol}, {atol})")
        self.model, self.method = model, method
        self.dt = float(dt)
        self.n_sub = max(1, int(np.ceil(self.dt / float(h if h is not None else dt) - 1e-9)))
        self.h = self.dt / self.n_sub
        self.rtol, self.atol = float(rtol), float(atol)
        self.kern = kernels(model)
        self.calls = _calls(model)
        self.stats = StepStats()
        self._W: np.ndarray | None = None  # (N, n, n) inverses of I - h/2 J
        self._h_of_W = self.h
        self._buf: dict[str, np.ndarray] = {}

    @property
    def backend(self) -> str:
        """``"cc"`` (compiled) or ``"casadi"`` (virtual machine)."""
        return "cc" if self.calls.compiled else "casadi"

    # --- public API ---------------------------------------------------------------------
    def step(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """States one control period later.

        Parameters
        ----------
        x : numpy.ndarray
            States, (N, n_x) (or (n_x,) for one plant).
        u : numpy.ndarray
            Inputs held over the period, (N, n_u) or (n_u,) shared by all plants.
        p : numpy.ndarray
            Packed parameters, (N, n_p) or (n_p,) shared by all plants.

        Returns
        -------
        numpy.ndarray
            States after ``dt``, the shape of ``x``.
        """
        single = np.ndim(x) == 1
        X = np.atleast_2d(np.asarray(x, dtype=float))
        n = X.shape[0]
        U = self._rows(u, n, self.kern.n_u)
        P = self._rows(p, n, self.kern.n_p)
        out = self.advance(X, [(U, U, P, P)] * self.n_sub, self.h)
        return out[0] if single else out

    def outputs(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """All model outputs (``model.output_names``), (N, n_y) (or (n_y,))."""
        single = np.ndim(x) == 1
        X = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=float)))
        Y = self.kern.h(X, self._rows(u, X.shape[0], self.kern.n_u),
                        self._rows(p, X.shape[0], self.kern.n_p))
        return Y[0] if single else Y

    def reset_rows(self, rows: Sequence[int] | np.ndarray | None = None) -> None:
        """Forget the kept iteration matrices (of ``rows``; None: all)."""
        if rows is None or self._W is None:
            self._W = None
        else:
            self._W[np.asarray(rows, dtype=np.intp)] = np.nan

    # --- engine ------------------------------------------------------------------------
    @staticmethod
    def _rows(a, n: int, width: int) -> np.ndarray:
        arr = np.asarray(a, dtype=float)
        if arr.ndim == 1 and arr.size == width:
            return np.ascontiguousarray(np.broadcast_to(arr, (n, width)))
        if arr.shape != (n, width):
            raise ParameterError(f"expected shape ({n}, {width}) or ({width},), got "
                                 f"{arr.shape}")
        return np.ascontiguousarray(arr)

    def _buffers(self, n: int) -> dict[str, np.ndarray]:
        b = self._buf
        if b.get("x") is None or b["x"].shape[0] != n:
            nx, nu, npar = self.kern.n_x, self.kern.n_u, self.kern.n_p
            b.clear()
            for k, w in (("x", nx), ("fx", nx), ("z", nx), ("fz", nx), ("ua", nu),
                         ("ub", nu), ("pa", npar), ("pb", npar)):
                b[k] = np.zeros((n, w))
            b["err"] = np.zeros((n, 1))
            b["c"] = np.zeros(3)
        return b

    def advance(self, X: np.ndarray,
                segments: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]],
                h: float) -> np.ndarray:
        """Integrate rows ``X`` (N, n_x) over ``len(segments)`` substeps of length ``h``.

        ``segments[k] = (U_a, U_b, P_a, P_b)``: inputs and parameters, (N, ·) arrays, at
        the start and the end of substep k (the same arrays for a zero-order hold; the
        trapezoidal rule uses both ends, RK4 the average for its midpoint stages).
        """
        n, nx = X.shape
        b = self._buffers(n)
        np.copyto(b["x"], X)
        b["c"][:] = (h, self.rtol, self.atol)
        if self.method == "rk4":
            for Ua, Ub, Pa, Pb in segments:
                for k, v in (("ua", Ua), ("ub", Ub), ("pa", Pa), ("pb", Pb)):
                    np.copyto(b[k], v)
                self.calls("rk4", [b["x"], b["ua"], b["ub"], b["pa"], b["pb"], b["c"]],
                           [b["z"]])
                b["x"], b["z"] = b["z"], b["x"]
            self.stats.steps += n * len(segments)
            self.stats.f_evals += 4 * n * len(segments)
            return b["x"].copy()
        if self._W is None or self._W.shape[0] != n or self._h_of_W != h:
            self._W = np.full((n, nx, nx), np.nan)
            self._h_of_W = h
        W = self._W
        prev = None
        for Ua, Ub, Pa, Pb in segments:
            same = prev is not None and ((prev[0] is Ua and prev[1] is Pa) or (
                np.array_equal(prev[0], Ua) and np.array_equal(prev[1], Pa)))
            if not same:
                self.calls("rhs_only", [b["x"], np.ascontiguousarray(Ua),
                                        np.ascontiguousarray(Pa)], [b["fx"]])
                self.stats.f_evals += n
            prev = (Ub, Pb)
            stale = np.isnan(W[:, 0, 0])
            if stale.any():
                self._refresh(np.flatnonzero(stale), b["x"], Ua, Pa, h)
            if Ub is not b["ub"]:
                np.copyto(b["ub"], Ub)
                np.copyto(b["pb"], Pb)
            self.calls("trap2", [b["x"], b["fx"], W, b["ub"], b["pb"], b["c"]],
                       [b["z"], b["fz"], b["err"]])
            self.stats.f_evals += 3 * n
            bad = ~(b["err"][:, 0] <= 1.0)
            if bad.any():
                self._redo(np.flatnonzero(bad), b, Ua, Pa, h)
            b["x"], b["z"] = b["z"], b["x"]
            b["fx"], b["fz"] = b["fz"], b["fx"]
            self.stats.steps += n
        return b["x"].copy()

    def _refresh(self, rows: np.ndarray, X, U, P, h) -> None:
        J = self.kern.jac_fd(np.ascontiguousarray(X[rows]), np.ascontiguousarray(U[rows]),
                             np.ascontiguousarray(P[rows]))
        self._W[rows] = np.linalg.inv(np.eye(self.kern.n_x)[None] - 0.5 * h * J)
        self.stats.jac_evals += len(rows)
        self.stats.f_evals += len(rows) * (self.kern.n_x + 1)

    def _redo(self, rows: np.ndarray, b, Ua, Pa, h) -> None:
        """Rows whose Newton iteration did not converge: fresh matrix, six corrections."""
        self.stats.newton_failures += len(rows)
        self._refresh(rows, b["x"], Ua, Pa, h)
        sub = [np.ascontiguousarray(b[k][rows]) for k in ("x", "fx")]
        zs, fzs, es = (np.zeros((len(rows), w)) for w in (self.kern.n_x, self.kern.n_x, 1))
        self.calls("trap6", [*sub, np.ascontiguousarray(self._W[rows]),
                             np.ascontiguousarray(b["ub"][rows]),
                             np.ascontiguousarray(b["pb"][rows]), b["c"]], [zs, fzs, es])
        self.stats.f_evals += 7 * len(rows)
        if not np.all(es[:, 0] <= 1.0):
            raise ModelError(
                f"trapezoidal step: Newton did not converge for plant(s) "
                f"{rows[~(es[:, 0] <= 1.0)].tolist()} at h = {h:.3g} s even with a fresh "
                "iteration matrix; use a smaller substep")
        b["z"][rows], b["fz"][rows], b["err"][rows] = zs, fzs, es


def integrate(model: SymbolicModel, x0: np.ndarray, t_out: np.ndarray,
              u_of_t: Callable[[np.ndarray], np.ndarray],
              p_of_t: Callable[[np.ndarray], np.ndarray],
              breakpoints: Sequence[float] = (), h: float = 1e-4,
              method: str = "trapezoidal", rtol: float = 1e-6, atol: float = 1e-9,
              progress: Callable[[float], None] | None = None,
              ) -> tuple[np.ndarray, StepStats]:
    """One plant from ``x0`` on the output grid ``t_out`` with scheduled u and p.

    Parameters
    ----------
    model : SymbolicModel
        The plant.
    x0 : numpy.ndarray
        State at ``t_out[0]``.
    t_out : numpy.ndarray
        Increasing output times (s).
    u_of_t, p_of_t : callable
        Inputs ``(n_t,) -> (n_t, n_u)`` and packed parameters ``(n_t,) -> (n_t, n_p)``
        at given times (piecewise linear schedules are integrated exactly at their
        breakpoints, which become substep ends).
    breakpoints : sequence of float
        Schedule breakpoints (s): substeps end there.
    h : float
        Largest substep (s).
    method, rtol, atol
        See :class:`BatchedStep`.
    progress : callable, optional
        Called with the time reached after each output interval.

    Returns
    -------
    (numpy.ndarray, StepStats)
        States at ``t_out`` (n_t, n_x) and the work counters.
    """
    t_out = np.asarray(t_out, dtype=float)
    stepper = BatchedStep(model, dt=h, h=h, method=method, rtol=rtol, atol=atol)
    X = np.empty((t_out.size, model.n_states))
    x = np.ascontiguousarray(np.asarray(x0, dtype=float)[None, :])
    X[0] = x[0]
    bps = np.asarray(sorted(breakpoints), dtype=float)
    for k in range(t_out.size - 1):
        a, b = t_out[k], t_out[k + 1]
        inner = bps[(bps > a + 1e-12) & (bps < b - 1e-12)]
        for c0, c1 in zip([a, *inner], [*inner, b], strict=True):
            m = max(1, int(np.ceil((c1 - c0) / h - 1e-9)))
            ts = np.linspace(c0, c1, m + 1)
            # schedules at each substep's ends; at the segment's end the left limit
            # (a step schedule switches there)
            t_lo, t_hi = ts[:-1], ts[1:].copy()
            t_hi[-1] -= 1e-12 * max(1.0, abs(c1))
            Ua, Ub = u_of_t(t_lo), u_of_t(t_hi)
            Pa, Pb = p_of_t(t_lo), p_of_t(t_hi)
            segs = [(np.ascontiguousarray(Ua[i]), np.ascontiguousarray(Ub[i]),
                     np.ascontiguousarray(Pa[i]), np.ascontiguousarray(Pb[i]))
                    for i in range(m)]
            x = stepper.advance(x, segs, (c1 - c0) / m)
        X[k + 1] = x[0]
        if progress is not None:
            progress(float(b))
    return X, stepper.stats
