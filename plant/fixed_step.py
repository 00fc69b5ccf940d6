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
import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from plant import compiled
from plant.errors import ModelError, ParameterError, unknown_choice
from plant.symbolic import SymbolicModel, per_model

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

    @property
    def has_compiled_outputs(self) -> bool:
        """True if the outputs run compiled (compiles them on first use)."""
        return self._raw("h") is not None

    def f(self, X: np.ndarray, U: np.ndarray, P: np.ndarray, out: np.ndarray) -> None:
        """``out[k] = f(X[k], U[k], P[k])`` (U, P may be 1-D: shared by all rows)."""
        _calls(self.model)("rhs_only", [X, U, P], [out])

    def bind_f(self, x: np.ndarray, u: np.ndarray, p: np.ndarray, out: np.ndarray
               ) -> Callable[[], None] | None:
        """A zero-argument callable writing ``f(x, u, p)`` into ``out`` (1-D buffers,
        evaluated where they are at call time), or None without a compiled library."""
        calls = _calls(self.model)
        if calls.lib is None:
            return None
        return calls.lib.raw("rhs_only").bind_batch([x, u, p], [out])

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


@per_model
def kernels(model: SymbolicModel) -> ModelKernels:
    """The (per-process cached) :class:`ModelKernels` of ``model``."""
    return ModelKernels(model)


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
/* Trapezoidal substeps of many rows, simplified Newton on the reduced unknowns.

   States i with xdot_i = x_j (positions whose derivative is a velocity state) are
   eliminated exactly: z_i = x_i + h/2 (x_j + z_j). Newton runs on the other M states
   with the iteration matrix W = I - h/2 (J_RR + h/2 J_RE) kept as its LU factors
   between substeps and calls; it is refreshed (forward differences of the compiled f,
   M + 1 evaluations) when the LU is missing, made for another h, or the iteration with
   the kept one fails to converge in kmax corrections; then the substep is redone.
   Row k starts at substep done[k] and stops at n_sub or at the first substep that
   fails with a fresh matrix (done[k] tells where). */
static const int mtb_red[@M@] = {@RED@};
static const int mtb_part[@NX@] = {@PART@};

static int mtb_f(const casadi_real* x, const casadi_real* u, const casadi_real* p,
                 casadi_real* out, casadi_int* iw, casadi_real* w) {
  const casadi_real* arg[@SZ_ARG@];
  casadi_real* res[@SZ_RES@];
  int i;
  for (i = 0; i < @SZ_ARG@; ++i) arg[i] = 0;
  for (i = 0; i < @SZ_RES@; ++i) res[i] = 0;
  arg[0] = x; arg[1] = u; arg[2] = p; res[0] = out;
  return @RHS@(arg, res, iw, w, 0);
}

/* W = I - h/2 dF/dz_R at x by forward differences, LU-factorised in place (row-major,
   partial pivoting). Returns 1 if f fails, 2 if W is singular. */
static int mtb_refresh(const casadi_real* x, const casadi_real* u, const casadi_real* p,
                       casadi_real h, casadi_real dmin, casadi_real* A, int* piv,
                       casadi_real* xp, casadi_real* f0, casadi_real* fp,
                       casadi_int* iw, casadi_real* w, long long* nf) {
  const int nx = @NX@, m = @M@;
  int c, r, i, k, best;
  for (i = 0; i < nx; ++i) xp[i] = x[i];
  if (mtb_f(x, u, p, f0, iw, w)) return 1;
  ++*nf;
  for (c = 0; c < m; ++c) {
    const int s = mtb_red[c];
    const casadi_real d = 1.4901161193847656e-08 * (fabs(x[s]) > dmin ? fabs(x[s]) : dmin);
    xp[s] = x[s] + d;
    for (i = 0; i < nx; ++i) if (mtb_part[i] == s) xp[i] = x[i] + 0.5 * h * d;
    if (mtb_f(xp, u, p, fp, iw, w)) return 1;
    ++*nf;
    for (r = 0; r < m; ++r)
      A[r * m + c] = (r == c ? 1.0 : 0.0) - 0.5 * h * (fp[mtb_red[r]] - f0[mtb_red[r]]) / d;
    xp[s] = x[s];
    for (i = 0; i < nx; ++i) if (mtb_part[i] == s) xp[i] = x[i];
  }
  for (k = 0; k < m; ++k) {
    casadi_real amax = fabs(A[k * m + k]), t;
    best = k;
    for (r = k + 1; r < m; ++r)
      if (fabs(A[r * m + k]) > amax) { amax = fabs(A[r * m + k]); best = r; }
    piv[k] = best;
    if (!(amax > 0)) return 2;
    if (best != k)
      for (c = 0; c < m; ++c) {
        t = A[k * m + c]; A[k * m + c] = A[best * m + c]; A[best * m + c] = t;
      }
    for (r = k + 1; r < m; ++r) {
      const casadi_real l = A[r * m + k] / A[k * m + k];
      A[r * m + k] = l;
      if (l != 0) for (c = k + 1; c < m; ++c) A[r * m + c] -= l * A[k * m + c];
    }
  }
  return 0;
}

static void mtb_solve(const casadi_real* A, const int* piv, casadi_real* b) {
  const int m = @M@;
  int k, c;
  for (k = 0; k < m; ++k) {
    if (piv[k] != k) { casadi_real t = b[k]; b[k] = b[piv[k]]; b[piv[k]] = t; }
    for (c = 0; c < k; ++c) b[k] -= A[k * m + c] * b[c];
  }
  for (k = m - 1; k >= 0; --k) {
    for (c = k + 1; c < m; ++c) b[k] -= A[k * m + c] * b[c];
    b[k] /= A[k * m + k];
  }
}

/* opt: rtol, atol, divergence limit of the contraction rate, FD floor of |x| */
CASADI_SYMBOL_EXPORT int mtb_trap(int n_rows, int n_sub, int kmax, casadi_real* X,
    casadi_real* LU, int* PIV, casadi_real* HLU, casadi_real* ETA,
    const casadi_real* UA, const casadi_real* UB, const casadi_real* PA,
    const casadi_real* PB, long long su_row, long long su_step, long long sp_row,
    long long sp_step, const casadi_real* H, long long h_step, const int* restart,
    casadi_real* XOUT, const int* rec, int n_rec, const casadi_real* opt, int* done,
    long long* cnt, casadi_int* iw, casadi_real* w, casadi_real* tmp) {
  const int nx = @NX@, m = @M@;
  const casadi_real rtol = opt[0], atol = opt[1], div = opt[2], dmin = opt[3];
  casadi_real *fx = tmp, *base = tmp + nx, *z = tmp + 2 * nx, *fz = tmp + 3 * nx,
              *r = tmp + 4 * nx, *xp = tmp + 5 * nx, *f0 = tmp + 6 * nx, *fp = tmp + 7 * nx;
  int k, j, it, i, c, ok, fresh, j0, code;
  for (k = 0; k < n_rows; ++k) {
    casadi_real* x = X + (long long) k * nx;
    casadi_real* A = LU + (long long) k * m * m;
    int* piv = PIV + (long long) k * m;
    j0 = done[k];
    for (j = j0; j < n_sub; ++j) {
      const casadi_real h = H[j * h_step];
      const casadi_real* ub = UB + k * su_row + j * su_step;
      const casadi_real* pb = PB + k * sp_row + j * sp_step;
      if (j == j0 || (restart && restart[j])) {
        if (mtb_f(x, UA + k * su_row + j * su_step, PA + k * sp_row + j * sp_step, fx, iw, w))
          return 1;
        ++cnt[0];
      }
      fresh = 0;
      if (!(HLU[k] == h)) {
        code = mtb_refresh(x, ub, pb, h, dmin, A, piv, xp, f0, fp, iw, w, cnt);
        if (code) { HLU[k] = 0; done[k] = j; if (code == 1) return 1; break; }
        HLU[k] = h; fresh = 1; ++cnt[1];
      }
      for (;;) {
        casadi_real prev = 0, est = 1e300, theta = 1, nrm;
        ok = 0;
        ETA[k] = pow(ETA[k] > 1e-4 ? ETA[k] : 1e-4, 0.8);
        for (i = 0; i < nx; ++i) {
          base[i] = x[i] + 0.5 * h * fx[i];
          z[i] = x[i] + h * fx[i];
        }
        for (i = 0; i < nx; ++i) if (mtb_part[i] >= 0) z[i] = base[i] + 0.5 * h * z[mtb_part[i]];
        for (it = 0; it < kmax; ++it) {
          if (mtb_f(z, ub, pb, fz, iw, w)) return 1;
          ++cnt[0];
          for (c = 0; c < m; ++c)
            r[c] = z[mtb_red[c]] - base[mtb_red[c]] - 0.5 * h * fz[mtb_red[c]];
          mtb_solve(A, piv, r);
          nrm = 0;
          for (c = 0; c < m; ++c) {
            const int s = mtb_red[c];
            casadi_real q;
            z[s] -= r[c];
            q = fabs(r[c]) / (atol + rtol * fabs(z[s]));
            if (!(q <= nrm)) nrm = q; /* NaN propagates */
          }
          for (i = 0; i < nx; ++i) if (mtb_part[i] >= 0) {
            const casadi_real zi = base[i] + 0.5 * h * z[mtb_part[i]];
            const casadi_real q = fabs(zi - z[i]) / (atol + rtol * fabs(zi));
            z[i] = zi;
            if (!(q <= nrm)) nrm = q;
          }
          if (!(nrm == nrm)) break;
          if (it == 0) {
            est = nrm * ETA[k];
          } else {
            theta = nrm / (prev > 1e-300 ? prev : 1e-300);
            if (theta < 0.9) ETA[k] = theta / (1 - theta);
            est = nrm * (theta < 0.9 ? theta / (1 - theta) : 10.0);
          }
          if (est <= 1.0) { ok = 1; break; }
          if (it > 0 && theta >= div) break; /* diverging */
          prev = nrm;
        }
        if (ok || fresh >= 3) break;
        ++cnt[2];
        /* the first refresh at the substep's start; after a failure with a fresh
           matrix, at the last iterate (Newton with matrix updates, e.g. a contact
           switching inside the substep) */
        {
          const casadi_real* at = x;
          if (fresh) {
            int fin = 1;
            for (i = 0; i < nx; ++i) if (!(z[i] - z[i] == 0)) { fin = 0; break; }
            if (!fin) break;
            at = z;
          }
          for (i = 0; i < nx; ++i) r[i] = at[i];
        }
        code = mtb_refresh(r, ub, pb, h, dmin, A, piv, xp, f0, fp, iw, w, cnt);
        if (code) { HLU[k] = 0; if (code == 1) return 1; break; }
        ++cnt[1];
        ++fresh;
      }
      if (!ok) { done[k] = j; break; }
      if (mtb_f(z, ub, pb, fx, iw, w)) return 1; /* f at the accepted state */
      ++cnt[0];
      for (i = 0; i < nx; ++i) x[i] = z[i];
      ++cnt[3];
      done[k] = j + 1;
      if (rec && rec[j] >= 0)
        for (i = 0; i < nx; ++i) XOUT[((long long) k * n_rec + rec[j]) * nx + i] = x[i];
    }
  }
  return 0;
}

/* RK4 substeps of many rows with the generated rk4(x, ua, ub, pa, pb, c) (same layout of
   inputs, parameters, substep lengths and recorded outputs as mtb_trap). */
CASADI_SYMBOL_EXPORT int mtb_rk4(int n_rows, int n_sub, casadi_real* X,
    const casadi_real* UA, const casadi_real* UB, const casadi_real* PA,
    const casadi_real* PB, long long su_row, long long su_step, long long sp_row,
    long long sp_step, const casadi_real* H, long long h_step, casadi_real* XOUT,
    const int* rec, int n_rec, casadi_int* iw, casadi_real* w, casadi_real* tmp) {
  const int nx = @NX@;
  const casadi_real* arg[@SZ_ARG_RK@];
  casadi_real* res[@SZ_RES_RK@];
  casadi_real c[3] = {0, 0, 0};
  int k, j, i;
  for (i = 0; i < @SZ_ARG_RK@; ++i) arg[i] = 0;
  for (i = 0; i < @SZ_RES_RK@; ++i) res[i] = 0;
  for (k = 0; k < n_rows; ++k) {
    casadi_real* x = X + (long long) k * nx;
    for (j = 0; j < n_sub; ++j) {
      c[0] = H[j * h_step];
      arg[0] = x;
      arg[1] = UA + k * su_row + j * su_step;
      arg[2] = UB + k * su_row + j * su_step;
      arg[3] = PA + k * sp_row + j * sp_step;
      arg[4] = PB + k * sp_row + j * sp_step;
      arg[5] = c;
      res[0] = tmp;
      if (rk4(arg, res, iw, w, 0)) return 1;
      for (i = 0; i < nx; ++i) x[i] = tmp[i];
      if (rec && rec[j] >= 0)
        for (i = 0; i < nx; ++i) XOUT[((long long) k * n_rec + rec[j]) * nx + i] = x[i];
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
        self.red, self.part = reduction(model)
        src = (_TRAP_C.replace("@NX@", str(model.n_states))
               .replace("@M@", str(self.red.size))
               .replace("@RED@", ", ".join(str(int(i)) for i in self.red))
               .replace("@PART@", ", ".join(str(int(i)) for i in self.part))
               .replace("@SZ_ARG@", str(max(int(rhs.sz_arg()), 3)))
               .replace("@SZ_RES@", str(max(int(rhs.sz_res()), 1)))
               .replace("@RHS@", "rhs_only")
               .replace("@SZ_ARG_RK@", str(max(int(self.fns["rk4"].sz_arg()), 6)))
               .replace("@SZ_RES_RK@", str(max(int(self.fns["rk4"].sz_res()), 1))))
        self.lib = compiled.model_library(model, "fixed_step", list(self.fns.values()),
                                          c_source=src)
        self._raw: dict[str, compiled.RawFunction] = {}
        self._binds: dict[tuple, Callable[[], None]] = {}
        self.trap = None
        self.rk4 = None
        self.rk4_sizes = (0, 0)
        self.rhs_sizes = (int(rhs.sz_iw()), int(rhs.sz_w()))
        if self.lib is not None:
            fn = self.lib.symbol("mtb_trap")
            fn.argtypes = ([ctypes.c_int] * 3 + [ctypes.c_void_p] * 9
                           + [ctypes.c_longlong] * 4 + [ctypes.c_void_p, ctypes.c_longlong]
                           + [ctypes.c_void_p] * 3 + [ctypes.c_int] + [ctypes.c_void_p] * 6)
            fn.restype = ctypes.c_int
            self.trap = fn
            rk = self.lib.symbol("mtb_rk4")
            rk.argtypes = ([ctypes.c_int] * 2 + [ctypes.c_void_p] * 5 + [ctypes.c_longlong] * 4
                           + [ctypes.c_void_p, ctypes.c_longlong, ctypes.c_void_p,
                              ctypes.c_void_p, ctypes.c_int] + [ctypes.c_void_p] * 3)
            rk.restype = ctypes.c_int
            self.rk4 = rk
            f4 = self.fns["rk4"]
            self.rk4_sizes = (int(f4.sz_iw()), int(f4.sz_w()))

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


@per_model
def _calls(model: SymbolicModel) -> _Calls:
    return _Calls(model)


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
            raise unknown_choice("fixed-step method", method, METHODS)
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
        # per row: LU factors of the iteration matrix, pivots, the substep length they
        # were made for (0: none) and the observed contraction rate
        self._LU = np.zeros((0, 0, 0))
        self._piv = np.zeros((0, 0), dtype=np.int32)
        self._hlu = np.zeros(0)
        self._eta = np.ones(0)
        self._vm_lu: dict[int, tuple[np.ndarray, np.ndarray]] = {}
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
        if rows is None:
            self._hlu[:] = 0.0
        else:
            idx = np.asarray(rows, dtype=np.intp)
            # rows beyond the kept batch have no matrix yet (before the first step)
            self._hlu[idx[idx < self._hlu.shape[0]]] = 0.0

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
        if self.method == "rk4" and self.calls.rk4 is not None:
            UA, UB, PA, PB, strides = self._layout(segments, n)
            self._drive_rk4(b["x"], len(segments), UA, UB, PA, PB, strides, np.array([h]), 0)
            return b["x"].copy()
        if self.method == "rk4":  # casadi's virtual machine, one call per substep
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

    def _state(self, n: int) -> None:
        """Per-row Newton state: LU factors, pivots, their substep length, rate."""
        m = self.calls.red.size
        if self._LU.shape[0] != n or self._LU.shape[1] != m:
            self._LU = np.zeros((n, m, m))
            self._piv = np.zeros((n, m), dtype=np.int32)
            self._hlu = np.zeros(n)
            self._eta = np.ones(n)

    @staticmethod
    def _layout(segments, n: int):
        """Flat input/parameter arrays of the substeps and their strides (row, substep)."""
        zoh = all(sg[1] is segments[0][1] and sg[3] is segments[0][3] for sg in segments)
        if zoh:  # one input/parameter row per plant for every substep
            UA, UB = segments[0][0], segments[0][1]
            PA, PB = segments[0][2], segments[0][3]
            return UA, UB, PA, PB, (UB.shape[1], 0, PB.shape[1], 0)
        if n != 1:  # one plant, inputs and parameters per substep
            raise ParameterError("scheduled inputs need one plant per call")
        UA, UB, PA, PB = (np.vstack([sg[i] for sg in segments]) for i in range(4))
        return UA, UB, PA, PB, (0, UB.shape[1], 0, PB.shape[1])

    def _trapezoidal(self, X, segments, h) -> np.ndarray:
        UA, UB, PA, PB, strides = self._layout(segments, X.shape[0])
        self._drive(X, len(segments), UA, UB, PA, PB, strides, np.array([h]), 0)
        return X

    def _drive_rk4(self, X: np.ndarray, n_sub: int, UA, UB, PA, PB,
                   strides: tuple[int, int, int, int], H: np.ndarray, h_step: int,
                   rec: np.ndarray | None = None, XOUT: np.ndarray | None = None) -> None:
        """RK4 substeps of every row of ``X`` in one compiled call (layout of
        :meth:`_drive`)."""
        n = X.shape[0]
        UA, UB, PA, PB, H = (np.ascontiguousarray(a, dtype=float) for a in (UA, UB, PA, PB, H))
        rk4 = self.calls.rk4
        if rk4 is None:
            raise ModelError("compiled RK4 driver unavailable")
        iw = np.zeros(max(self.calls.rk4_sizes[0], 1), dtype=np.int64)
        w = np.zeros(max(self.calls.rk4_sizes[1], 1))
        tmp = np.zeros(X.shape[1])
        rc = None if rec is None else np.ascontiguousarray(rec, dtype=np.int32)
        n_rec = 0 if XOUT is None else XOUT.shape[0] // n
        if rk4(n, n_sub, X.ctypes.data, UA.ctypes.data, UB.ctypes.data, PA.ctypes.data,
               PB.ctypes.data, *strides, H.ctypes.data, h_step,
               None if XOUT is None else XOUT.ctypes.data,
               None if rc is None else rc.ctypes.data, n_rec, iw.ctypes.data,
               w.ctypes.data, tmp.ctypes.data):
            raise ModelError("compiled RK4 step failed (right-hand side)")
        self.stats.steps += n * n_sub
        self.stats.f_evals += 4 * n * n_sub

    def _drive(self, X: np.ndarray, n_sub: int, UA: np.ndarray, UB: np.ndarray,
               PA: np.ndarray, PB: np.ndarray, strides: tuple[int, int, int, int],
               H: np.ndarray, h_step: int, restart: np.ndarray | None = None,
               rec: np.ndarray | None = None, XOUT: np.ndarray | None = None) -> None:
        """Trapezoidal substeps ``0 .. n_sub - 1`` of every row of ``X`` (in place).

        Substep j of row k uses the inputs ``UA``/``UB`` (start/end) at offset
        ``k * strides[0] + j * strides[1]`` and the parameters ``PA``/``PB`` at
        ``k * strides[2] + j * strides[3]`` (flat float64 arrays), the length
        ``H[j * h_step]``; f is re-evaluated at a substep's start where ``restart[j]``;
        ``XOUT[k * n_rec + rec[j]]`` receives the state after substep j where
        ``rec[j] >= 0``.
        """
        n, nx = X.shape
        self._state(n)
        UA, UB, PA, PB, H = (np.ascontiguousarray(a, dtype=float) for a in (UA, UB, PA, PB, H))
        done = np.zeros(n, dtype=np.int32)
        cnt = np.zeros(4, dtype=np.int64)
        opt = np.array([self.rtol, self.atol, _DIVERGING, self.atol / self.rtol])
        trap = self.calls.trap
        if trap is not None:
            iw = np.zeros(max(self.calls.rhs_sizes[0], 1), dtype=np.int64)
            w = np.zeros(max(self.calls.rhs_sizes[1], 1))
            tmp = np.zeros(8 * nx)
            rs = None if restart is None else np.ascontiguousarray(restart, dtype=np.int32)
            rc = None if rec is None else np.ascontiguousarray(rec, dtype=np.int32)
            n_rec = 0 if XOUT is None else XOUT.shape[0] // n
            if trap(n, n_sub, _KMAX, X.ctypes.data, self._LU.ctypes.data,
                    self._piv.ctypes.data, self._hlu.ctypes.data, self._eta.ctypes.data,
                    UA.ctypes.data, UB.ctypes.data, PA.ctypes.data, PB.ctypes.data,
                    *strides, H.ctypes.data, h_step,
                    None if rs is None else rs.ctypes.data,
                    None if XOUT is None else XOUT.ctypes.data,
                    None if rc is None else rc.ctypes.data, n_rec, opt.ctypes.data,
                    done.ctypes.data, cnt.ctypes.data, iw.ctypes.data, w.ctypes.data,
                    tmp.ctypes.data):
                raise ModelError("compiled trapezoidal step failed (right-hand side)")
        else:
            _drive_vm(self, X, n_sub, UA.ravel(), UB.ravel(), PA.ravel(), PB.ravel(),
                      strides, H, h_step, restart, rec, XOUT, opt, done, cnt)
        self.stats.f_evals += int(cnt[0])
        self.stats.jac_evals += int(cnt[1])
        self.stats.newton_failures += int(cnt[2])
        self.stats.steps += int(cnt[3])
        failed = np.flatnonzero(done < n_sub)
        if failed.size:
            j = int(done[failed[0]])
            raise ModelError(
                f"trapezoidal step: Newton did not converge for plant(s) {failed.tolist()} "
                f"at h = {float(H[j * h_step]):.3g} s even with a fresh iteration matrix; "
                "use a smaller substep")


_KMAX = 8
"""Corrections of one simplified Newton iteration before the matrix is refreshed."""
_DIVERGING = 2.0
"""Contraction rate taken as divergence (the matrix is refreshed at once)."""


def reduction(model: SymbolicModel) -> tuple[np.ndarray, np.ndarray]:
    """States kept in the Newton iteration of the trapezoidal rule, and the eliminated.

    A state i whose derivative is another state j (``xdot_i`` is the symbol ``x_j``: a
    position and its velocity) satisfies the trapezoidal rule exactly by
    ``z_i = x_i + h/2 (x_j + z_j)``, so only the other states are Newton unknowns (the
    frame: 48 of 88). Returns ``(kept, partner)``: the kept state indices and, per
    state, the index j of its velocity if it is eliminated, else -1 (a state whose
    velocity is itself eliminated is kept: no chains).
    """
    nx = model.n_states
    part = np.full(nx, -1, dtype=np.intp)
    x, xdot = model.x, model.xdot
    if isinstance(x, ca.SX) and isinstance(xdot, ca.SX):
        index = {}
        for j in range(nx):
            if x[j].is_symbolic():
                index[x[j].name()] = j
        for i in range(nx):
            e = xdot[i]
            if e.is_symbolic():
                j = index.get(e.name(), -1)
                if j >= 0 and j != i and ca.is_equal(e, x[j]):
                    part[i] = j
        changed = True
        while changed:
            changed = False
            for i in range(nx):
                if part[i] >= 0 and part[part[i]] >= 0:
                    part[i] = -1
                    changed = True
    return np.flatnonzero(part < 0), part


def _drive_vm(st: BatchedStep, X, n_sub, UA, UB, PA, PB, strides, H, h_step, restart,
              rec, XOUT, opt, done, cnt) -> None:
    """:meth:`BatchedStep._drive` on casadi's virtual machine (no compiler): the same
    iteration as the generated C, step for step."""
    from scipy.linalg import lu_factor, lu_solve

    rtol, atol, div, dmin = (float(v) for v in opt)
    red, part = st.calls.red, st.calls.part
    elim = np.flatnonzero(part >= 0)
    nu, npar = st.kern.n_u, st.kern.n_p
    f = st.model.f
    lus = st._vm_lu

    def fun(x, u, p):
        cnt[0] += 1
        return np.asarray(f(x, u, p), dtype=float).ravel()

    def refresh(k, x, u, p, h):
        f0 = fun(x, u, p)
        m = red.size
        A = np.eye(m)
        for c, s in enumerate(red):
            d = 1.4901161193847656e-08 * max(abs(x[s]), dmin)
            xp = x.copy()
            xp[s] += d
            xp[part == s] += 0.5 * h * d
            A[:, c] -= 0.5 * h * (fun(xp, u, p)[red] - f0[red]) / d
        lus[k] = lu_factor(A)
        st._hlu[k] = h
        cnt[1] += 1

    for k in range(X.shape[0]):
        x = X[k]
        fx = np.zeros_like(x)
        for j in range(int(done[k]), n_sub):
            h = float(H[j * h_step])
            ou, op_ = k * strides[0] + j * strides[1], k * strides[2] + j * strides[3]
            ub, pb = UB[ou:ou + nu], PB[op_:op_ + npar]
            if j == done[k] or (restart is not None and restart[j]):
                fx = fun(x, UA[ou:ou + nu], PA[op_:op_ + npar])
            fresh = 0
            if not (st._hlu[k] == h and k in lus):
                refresh(k, x, ub, pb, h)
                fresh = 1
            while True:
                st._eta[k] = max(st._eta[k], 1e-4) ** 0.8
                base = x + 0.5 * h * fx
                z = x + h * fx
                z[elim] = base[elim] + 0.5 * h * z[part[elim]]
                prev, est, theta, ok = 0.0, np.inf, 1.0, False
                for it in range(_KMAX):
                    fz = fun(z, ub, pb)
                    s = lu_solve(lus[k], z[red] - base[red] - 0.5 * h * fz[red])
                    z[red] -= s
                    nrm = float(np.max(np.abs(s) / (atol + rtol * np.abs(z[red])),
                                       initial=0.0))
                    ze = base[elim] + 0.5 * h * z[part[elim]]
                    if elim.size:
                        nrm = max(nrm, float(np.max(np.abs(ze - z[elim])
                                                    / (atol + rtol * np.abs(ze)))))
                    z[elim] = ze
                    if not np.isfinite(nrm):
                        break
                    if it == 0:
                        est = nrm * st._eta[k]
                    else:
                        theta = nrm / max(prev, 1e-300)
                        if theta < 0.9:
                            st._eta[k] = theta / (1 - theta)
                        est = nrm * (theta / (1 - theta) if theta < 0.9 else 10.0)
                    if est <= 1.0:
                        ok = True
                        break
                    if it > 0 and theta >= div:
                        break
                    prev = nrm
                if ok or fresh >= 3:
                    break
                cnt[2] += 1
                if fresh and not np.all(np.isfinite(z)):
                    break
                refresh(k, z.copy() if fresh else x, ub, pb, h)
                fresh += 1
            if not ok:
                done[k] = j
                break
            fx = fun(z, ub, pb)
            x[:] = z
            cnt[3] += 1
            done[k] = j + 1
            if rec is not None and rec[j] >= 0:
                XOUT[k * (XOUT.shape[0] // X.shape[0]) + rec[j]] = x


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
    X[0] = np.asarray(x0, dtype=float)
    if t_out.size < 2:
        return X, stepper.stats
    bps = np.asarray(sorted(breakpoints), dtype=float)
    inner = bps[(bps > t_out[0]) & (bps < t_out[-1])]
    if inner.size:  # breakpoints not (within 1e-12) on the output grid become edges
        near = np.abs(inner[:, None] - t_out[None, :]).min(axis=1) <= 1e-12
        inner = inner[~near]
    edges = np.union1d(t_out, inner)
    n_int = edges.size - 1
    span = np.diff(edges)
    m = np.maximum(1, np.ceil(span / h - 1e-9)).astype(np.intp)
    first = np.r_[0, np.cumsum(m)[:-1]]  # first substep of each interval
    out_row = np.searchsorted(t_out, edges[1:])  # output row an interval ends on
    on_grid = np.abs(t_out[np.minimum(out_row, t_out.size - 1)] - edges[1:]) <= 1e-12
    is_bp = (np.abs(edges[:-1, None] - bps[None, :]).min(axis=1) <= 1e-12 if bps.size
             else np.zeros(n_int, dtype=bool))
    # chunks of whole intervals, about 2 000 substeps each
    bounds = [0]
    acc = 0
    for i in range(n_int):
        acc += int(m[i])
        if acc >= 2000:
            bounds.append(i + 1)
            acc = 0
    if bounds[-1] != n_int:
        bounds.append(n_int)
    x = np.ascontiguousarray(X[:1].copy())
    for c0, c1 in itertools.pairwise(bounds):
        mi = m[c0:c1]
        idx = np.repeat(np.arange(c0, c1), mi)  # interval of each substep
        local = np.arange(idx.size) - np.repeat(first[c0:c1] - first[c0], mi)
        hs = span[idx] / m[idx]
        t_lo = edges[idx] + local * hs
        t_hi = edges[idx] + (local + 1) * hs
        last = local == m[idx] - 1
        # at an interval's end the left limit of the schedules (a step switches there)
        t_hi[last] = edges[idx[last] + 1] - 1e-12 * np.maximum(1.0, np.abs(edges[idx[last] + 1]))
        restart = (local == 0) & is_bp[idx]
        restart[0] = True
        rec = np.full(idx.size, -1, dtype=np.int32)
        rec[last] = np.where(on_grid[idx[last]], out_row[idx[last]], -1)
        U_a, U_b = u_of_t(t_lo), u_of_t(t_hi)
        P_a, P_b = p_of_t(t_lo), p_of_t(t_hi)
        if method == "rk4" and stepper.calls.rk4 is not None:
            nu, npar = stepper.kern.n_u, stepper.kern.n_p
            stepper._drive_rk4(x, idx.size, U_a, U_b, P_a, P_b, (0, nu, 0, npar), hs, 1,
                               rec, X)
        elif method == "rk4":
            for j in range(idx.size):
                x = stepper.advance(x, [(U_a[j:j + 1], U_b[j:j + 1], P_a[j:j + 1],
                                         P_b[j:j + 1])], float(hs[j]))
                if rec[j] >= 0:
                    X[rec[j]] = x[0]
        else:
            nu, npar = stepper.kern.n_u, stepper.kern.n_p
            stepper._drive(x, idx.size, U_a, U_b, P_a, P_b, (0, nu, 0, npar), hs, 1,
                           restart, rec, X)
        if progress is not None:
            progress(float(edges[c1]))
    return X, stepper.stats
