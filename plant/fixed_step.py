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

import ctypes
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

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
    """The generated functions of the fixed-step library.

    ``rhs_only(x, u, p) -> f`` (called by the hand-written trapezoidal driver
    ``mtb_trap_run`` of the same library) and ``rk4(x, ua, ub, pa, pb, c) -> z``, one
    RK4 substep with ``c = (h, ·, ·)`` and the inputs/parameters at the substep's ends.
    """
    nx, nu, npar = model.n_states, model.n_inputs, int(model.p.numel())
    f = ca.Function("rhs", [model.x, model.u, model.p], [model.xdot])
    x = ca.MX.sym("x", nx)
    ua, ub = ca.MX.sym("ua", nu), ca.MX.sym("u", nu)
    pa, pb = ca.MX.sym("pa", npar), ca.MX.sym("p", npar)
    c = ca.MX.sym("c", 3)
    h = c[0]
    um, pm = 0.5 * (ua + ub), 0.5 * (pa + pb)
    k1 = f(x, ua, pa)
    k2 = f(x + 0.5 * h * k1, um, pm)
    k3 = f(x + 0.5 * h * k2, um, pm)
    k4 = f(x + h * k3, ub, pb)
    return [
        ca.Function("rk4", [x, ua, ub, pa, pb, c],
                    [x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)]),
        ca.Function("rhs_only", [model.x, model.u, model.p], [model.xdot]),
    ]


_TRAP_C = r"""
/* Trapezoidal substeps of many rows with a simplified Newton iteration (early exit).
   Row k starts at substep done[k] and stops at n_sub or at the first substep whose
   iteration does not converge in kmax corrections (done[k] tells where). */
CASADI_SYMBOL_EXPORT int mtb_trap_run(int n_rows, int n_sub, int kmax,
    casadi_real* X, casadi_real* FX, const casadi_real* W,
    const casadi_real* UB, const casadi_real* PB,
    long long su_row, long long su_step, long long sp_row, long long sp_step,
    const casadi_real* c, int* done, casadi_real* eta, casadi_real* err,
    casadi_int* iw, casadi_real* w, casadi_real* tmp, long long* nf) {
  const int nx = @NX@;
  const casadi_real h = c[0], rtol = c[1], atol = c[2];
  casadi_real *base = tmp, *z = tmp + nx, *fz = tmp + 2 * nx, *r = tmp + 3 * nx;
  const casadi_real* arg[@SZ_ARG@];
  casadi_real* res[@SZ_RES@];
  int k, j, it, i, l, ok;
  for (i = 0; i < @SZ_ARG@; ++i) arg[i] = 0;
  for (i = 0; i < @SZ_RES@; ++i) res[i] = 0;
  for (k = 0; k < n_rows; ++k) {
    casadi_real* x = X + (long long) k * nx;
    casadi_real* fx = FX + (long long) k * nx;
    const casadi_real* Wk = W + (long long) k * nx * nx;
    for (j = done[k]; j < n_sub; ++j) {
      const casadi_real* ub = UB + k * su_row + j * su_step;
      const casadi_real* pb = PB + k * sp_row + j * sp_step;
      casadi_real prev = 0, est = 1e300, theta = 1, nrm;
      ok = 0;
      eta[k] = pow(eta[k] > 1e-4 ? eta[k] : 1e-4, 0.8);
      for (i = 0; i < nx; ++i) {
        base[i] = x[i] + 0.5 * h * fx[i];
        z[i] = x[i] + h * fx[i];
      }
      arg[1] = ub;
      arg[2] = pb;
      for (it = 0; it < kmax; ++it) {
        arg[0] = z;
        res[0] = fz;
        if (@RHS@(arg, res, iw, w, 0)) return 1;
        ++*nf;
        for (i = 0; i < nx; ++i) r[i] = z[i] - base[i] - 0.5 * h * fz[i];
        nrm = 0;
        for (i = 0; i < nx; ++i) {
          const casadi_real* wi = Wk + (long long) i * nx;
          casadi_real s = 0, q;
          for (l = 0; l < nx; ++l) s += wi[l] * r[l];
          z[i] -= s;
          q = fabs(s) / (atol + rtol * fabs(z[i]));
          if (!(q <= nrm)) nrm = q; /* NaN propagates */
        }
        if (!(nrm == nrm)) break;
        if (it == 0) {
          est = nrm * eta[k];
        } else {
          theta = nrm / (prev > 1e-300 ? prev : 1e-300);
          if (theta < 0.9) eta[k] = theta / (1 - theta);
          est = nrm * (theta < 0.9 ? theta / (1 - theta) : 10.0);
        }
        if (est <= 1.0) { ok = 1; break; }
        if (it > 0 && theta >= 2.0) break; /* diverging */
        prev = nrm;
      }
      err[k] = est;
      if (!ok) break;
      arg[0] = z;
      res[0] = fx; /* f at the accepted state: fx of the next substep */
      if (@RHS@(arg, res, iw, w, 0)) return 1;
      ++*nf;
      for (i = 0; i < nx; ++i) x[i] = z[i];
      done[k] = j + 1;
    }
  }
  return 0;
}
"""


class _Calls:
    """Row-wise calls of the step functions, compiled (cached binds) or on the VM."""

    def __init__(self, model: SymbolicModel) -> None:
        self.fns = {fn.name(): fn for fn in _step_functions(model)}
        rhs = self.fns["rhs_only"]
        src = (_TRAP_C.replace("@NX@", str(model.n_states))
               .replace("@SZ_ARG@", str(max(int(rhs.sz_arg()), 3)))
               .replace("@SZ_RES@", str(max(int(rhs.sz_res()), 1)))
               .replace("@RHS@", "rhs_only"))
        self.lib = compiled.model_library(model, "fixed_step", list(self.fns.values()),
                                          c_source=src)
        self._raw: dict[str, Any] = {}
        self._binds: dict[tuple, Callable[[], None]] = {}
        self.trap_run = None
        if self.lib is not None:
            fn = self.lib.symbol("mtb_trap_run")
            fn.argtypes = [ctypes.c_int] * 3 + [ctypes.c_void_p] * 5 + [ctypes.c_longlong] * 4 \
                + [ctypes.c_void_p] * 8
            fn.restype = ctypes.c_int
            self.trap_run = fn
            self.rhs_sizes = (int(rhs.sz_iw()), int(rhs.sz_w()))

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
    control period later. Each substep runs the simplified Newton iteration in C with an
    early exit (Hairer & Wanner IV.8: the error left after a correction is estimated
    from the observed contraction rate); the iteration matrix of every row is kept
    between calls and refreshed (forward-difference Jacobian of the compiled f) only
    when a row's iteration fails to converge in 8 corrections, and that substep is then
    redone. :meth:`reset_rows` drops the matrices of rows whose state jumps (an
    environment reset); it only changes how fast Newton converges.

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
        self._W: Any = None  # None, or (N, n, n) inverses of I - h/2 J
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
        n = X.shape[0]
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
        return self._trapezoidal(b["x"], segments, h).copy()

    def _trapezoidal(self, X, segments, h) -> np.ndarray:
        n, nx = X.shape
        if self._W is None or self._W.shape[0] != n or self._h_of_W != h:
            self._W = np.full((n, nx, nx), np.nan)
            self._eta = np.ones(n)
            self._h_of_W = h
        zoh = all(sg[1] is segments[0][1] and sg[3] is segments[0][3] for sg in segments)
        if zoh:  # one input/parameter row per plant for every substep
            UB = np.ascontiguousarray(segments[0][1])
            PB = np.ascontiguousarray(segments[0][3])
            strides = (UB.shape[1], 0, PB.shape[1], 0)
        else:  # one plant, inputs and parameters per substep
            if n != 1:
                raise ParameterError("scheduled inputs need one plant per call")
            UB = np.ascontiguousarray(np.vstack([sg[1] for sg in segments]))
            PB = np.ascontiguousarray(np.vstack([sg[3] for sg in segments]))
            strides = (0, UB.shape[1], 0, PB.shape[1])
        Ua0 = np.ascontiguousarray(segments[0][0])
        Pa0 = np.ascontiguousarray(segments[0][2])
        n_sub = len(segments)
        fx = np.empty_like(X)
        self.kern.f(X, Ua0, Pa0, fx)
        self.stats.f_evals += n
        done = np.zeros(n, dtype=np.int32)
        err = np.zeros(n)
        refreshed_at = np.full(n, -1)
        stale = np.isnan(self._W[:, 0, 0])
        while True:
            if stale.any():
                rows = np.flatnonzero(stale)
                k = np.minimum(done[rows], n_sub - 1)
                U_r = UB[rows] if strides[1] == 0 else UB[k]
                P_r = PB[rows] if strides[3] == 0 else PB[k]
                self._refresh(rows, X, U_r, P_r, h)
                refreshed_at[rows] = done[rows]
            before = done.copy()
            self._run(X, fx, UB, PB, strides, n_sub, h, done, err)
            self.stats.steps += int(np.sum(done - before))
            left = done < n_sub
            if not left.any():
                return X
            again = left & (refreshed_at == done)
            if again.any():
                raise ModelError(
                    f"trapezoidal step: Newton did not converge for plant(s) "
                    f"{np.flatnonzero(again).tolist()} at h = {h:.3g} s even with a fresh "
                    "iteration matrix; use a smaller substep")
            self.stats.newton_failures += int(np.count_nonzero(left))
            stale = left

    def _run(self, X, fx, UB, PB, strides, n_sub, h, done, err) -> None:
        """Rows from substep ``done[k]`` until ``n_sub`` or a Newton failure (in place)."""
        c = np.array([h, self.rtol, self.atol])
        W = self._W
        run = self.calls.trap_run
        if run is not None:
            nx = X.shape[1]
            iw = np.zeros(max(self.calls.rhs_sizes[0], 1), dtype=np.int64)
            w = np.zeros(max(self.calls.rhs_sizes[1], 1))
            tmp = np.zeros(4 * nx)
            nf = np.zeros(1, dtype=np.int64)
            if run(X.shape[0], n_sub, 8, X.ctypes.data, fx.ctypes.data, W.ctypes.data,
                   UB.ctypes.data, PB.ctypes.data, *strides, c.ctypes.data,
                   done.ctypes.data, self._eta.ctypes.data, err.ctypes.data,
                   iw.ctypes.data, w.ctypes.data, tmp.ctypes.data, nf.ctypes.data):
                raise ModelError("compiled trapezoidal step failed")
            self.stats.f_evals += int(nf[0])
            return
        # the same iteration on casadi's virtual machine (no compiler)
        f = self.model.f
        for k in range(X.shape[0]):
            x, fxk, Wk = X[k], fx[k], W[k]
            for j in range(int(done[k]), n_sub):
                ub = UB[k] if strides[1] == 0 else UB[j]
                pb = PB[k] if strides[3] == 0 else PB[j]
                self._eta[k] = max(self._eta[k], 1e-4) ** 0.8
                base = x + 0.5 * h * fxk
                z = x + h * fxk
                prev, est, theta, ok = 0.0, np.inf, 1.0, False
                for it in range(8):
                    fz = np.asarray(f(z, ub, pb)).ravel()
                    dz = Wk @ (z - base - 0.5 * h * fz)
                    z = z - dz
                    nrm = float(np.max(np.abs(dz) / (self.atol + self.rtol * np.abs(z))))
                    if not np.isfinite(nrm):
                        break
                    if it == 0:
                        est = nrm * self._eta[k]
                    else:
                        theta = nrm / max(prev, 1e-300)
                        if theta < 0.9:
                            self._eta[k] = theta / (1 - theta)
                        est = nrm * (theta / (1 - theta) if theta < 0.9 else 10.0)
                    if est <= 1.0:
                        ok = True
                        break
                    if it > 0 and theta >= 2.0:
                        break
                    prev = nrm
                err[k] = est
                if not ok:
                    break
                fxk[:] = np.asarray(f(z, ub, pb)).ravel()
                x[:] = z
                done[k] = j + 1
                self.stats.f_evals += it + 2

    def _refresh(self, rows: np.ndarray, X, U, P, h) -> None:
        J = self.kern.jac_fd(np.ascontiguousarray(X[rows]), np.ascontiguousarray(U),
                             np.ascontiguousarray(P))
        self._W[rows] = np.linalg.inv(np.eye(self.kern.n_x)[None] - 0.5 * h * J)
        self.stats.jac_evals += len(rows)
        self.stats.f_evals += len(rows) * (self.kern.n_x + 1)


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
            Ua, Ub, Pa, Pb = (np.ascontiguousarray(a) for a in (Ua, Ub, Pa, Pb))
            segs = [(Ua[i:i + 1], Ub[i:i + 1], Pa[i:i + 1], Pb[i:i + 1]) for i in range(m)]
            x = stepper.advance(x, segs, (c1 - c0) / m)
        X[k + 1] = x[0]
        if progress is not None:
            progress(float(b))
    return X, stepper.stats
