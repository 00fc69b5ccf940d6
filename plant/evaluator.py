"""Exact Jacobians through a model's local form, compiled (the four-magnet frame).

A model may carry a :class:`~plant.model_info.LocalForm` of its right-hand side. The
frame's is written in local point coordinates (plant/frame/model.py):
``xdot = B y(x, s)`` with ``s = L x`` the positions and velocities of the points where a
force acts or a gap is measured, ``y`` the local forces and the flux rates, ``B`` and
``L`` constant (:class:`~plant.model_info.LocalForm`). The chain rule gives the exact
Jacobian

    df/dx = B (∂y/∂x + ∂y/∂s L),

where ``∂y/∂x`` and ``∂y/∂s`` are small and sparse (each local force depends on its own
point and flux), so their generated code is about 15× smaller than the AD Jacobian of
``f`` (whose modal products make it ≈ 190 000 instructions, several minutes of gcc) and
compiles in seconds; the two dense products are numpy matrix products. The result equals
the AD Jacobian of ``f`` to round-off (tested to 1e-12 relative).

:class:`ModelEvaluator` bundles it with the compiled right-hand side for Newton
iterations (:mod:`plant.newton`), maps and eigen-analyses, one row or N rows (numpy
arrays in and out); :func:`evaluator` returns None for a model without a local form
(callers then use the model's own casadi functions). Without a compiler the same
functions run on casadi's virtual machine.
"""

from __future__ import annotations

import ctypes

import casadi as ca
import numpy as np
import scipy.sparse as sp

from plant import compiled
from plant.model_info import LocalForm
from plant.symbolic import SymbolicModel, per_model

__all__ = ["ModelEvaluator", "evaluator", "local_form"]


def local_form(model: SymbolicModel) -> LocalForm | None:
    """The :class:`LocalForm` of ``model`` if it describes exactly this model's states
    (a frame model as built; not a composition with actuator states), else None."""
    lf = getattr(model.info, "local", None)
    if not isinstance(lf, LocalForm) or lf.x is not model.x \
            or lf.B.shape[0] != model.n_states:
        return None
    return lf


class ModelEvaluator:
    """Right-hand side and exact Jacobian of a model on numpy rows, compiled.

    Parameters
    ----------
    model : SymbolicModel
        A model with a local form (:func:`local_form`), e.g. ``four-magnet``; for any
        other model the AD Jacobian of the model (casadi virtual machine) is used.
    """

    def __init__(self, model: SymbolicModel) -> None:
        from plant.fixed_step import kernels

        self.model = model
        self.n_x, self.n_u = model.n_states, model.n_inputs
        self.n_p = int(model.p.numel())
        self.kern = kernels(model)
        self.local = lf = local_form(model)
        self._raw = None
        self._buf1 = (np.zeros(self.n_x), np.zeros(self.n_u), np.zeros(self.n_p),
                      np.zeros(self.n_x))
        self._f1 = self.kern.bind_f(*self._buf1)
        if lf is None:
            return
        x, u, p = model.x, model.u, model.p
        Yx = ca.jacobian(lf.y, x)
        Ys_all = ca.jacobian(lf.y, lf.s)
        used = np.unique(np.asarray(Ys_all.sparsity().get_triplet()[1], dtype=np.intp))
        Ys = Ys_all[:, used.tolist()]
        Yx, Ys = ca.substitute([Yx, Ys], [lf.s], [lf.s_of_x])
        name = "".join(c if c.isalnum() else "_" for c in model.name)
        self._fn = ca.Function(f"{name}_jloc", [x, u, p], [Yx, Ys])
        self._yx = tuple(np.asarray(t, dtype=np.intp) for t in Yx.sparsity().get_triplet())
        self._ys = tuple(np.asarray(t, dtype=np.intp) for t in Ys.sparsity().get_triplet())
        self._nnz = (Yx.nnz(), Ys.nnz())
        self._n_y = lf.y.numel()
        self._L = np.ascontiguousarray(lf.L[used])
        self._B = sp.csr_matrix(lf.B)
        rows, cols = self._ys
        order = np.lexsort((cols, rows))
        self._ys_order = order
        self._L_rows = self._L[cols[order]]  # (nnz, n_x): the row of L each term scales
        self._ys_urows, self._ys_starts = np.unique(rows[order], return_index=True)
        self._jrows = None
        lib = compiled.model_library(model, "jloc", [self._fn],
                                     c_source=self._assembly_source())
        self._raw = None if lib is None else lib.raw(self._fn.name())
        if lib is not None:
            fn = lib.symbol("mtb_jac_rows")
            fn.argtypes = [ctypes.c_int] + [ctypes.c_void_p] * 3 + [ctypes.c_longlong] * 2 \
                + [ctypes.c_void_p] * 4
            fn.restype = ctypes.c_int
            self._jrows = fn
            f = self._fn
            self._jwork = (np.empty(self._nnz[0] + self._nnz[1] + self._n_y * self.n_x),
                           np.zeros(max(int(f.sz_iw()), 1), dtype=np.int64),
                           np.zeros(max(int(f.sz_w()), 1)))

    def _assembly_source(self) -> str:
        """C of ``mtb_jac_rows``: per row the local derivatives (the generated function)
        and ``B (Dx + Ds L)``, with B as CSR and the nonzero span of each row of L."""
        nx, ny, ns = self.n_x, self._n_y, self._L.shape[0]
        B = self._B
        lo = [int(np.flatnonzero(r)[0]) if r.any() else 0 for r in self._L]
        hi = [int(np.flatnonzero(r)[-1]) + 1 if r.any() else 0 for r in self._L]

        def ints(a) -> str:
            return ", ".join(str(int(v)) for v in a) or "0"

        def reals(a) -> str:
            return ", ".join(f"{float(v):.17g}" for v in a) or "0"

        f = self._fn
        return _ASSEMBLY_C.format(
            name=f.name(), nx=nx, ny=ny, nnzx=self._nnz[0], nnzs=self._nnz[1],
            nnzb=max(B.nnz, 1), sz_arg=max(int(f.sz_arg()), 3),
            sz_res=max(int(f.sz_res()), 2), jx_r=ints(self._yx[0]), jx_c=ints(self._yx[1]),
            js_r=ints(self._ys[0]), js_c=ints(self._ys[1]), ns=ns,
            L=reals(self._L.ravel()), lo=ints(lo), hi=ints(hi), bptr=ints(B.indptr),
            bidx=ints(B.indices), bval=reals(B.data))

    @property
    def compiled(self) -> bool:
        """True if the Jacobian's local derivatives run compiled."""
        return self._raw is not None

    @staticmethod
    def _rows(a, n: int, width: int) -> np.ndarray:
        arr = np.asarray(a, dtype=float)
        if arr.ndim == 1:
            return np.ascontiguousarray(np.broadcast_to(arr.ravel()[:width], (n, width)))
        return np.ascontiguousarray(arr)

    def f(self, X: np.ndarray, U: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Right-hand sides of N rows, (N, n_x) (U, P: (N, ·) or shared 1-D)."""
        X = np.ascontiguousarray(np.atleast_2d(X), dtype=float)
        n = X.shape[0]
        if n == 1 and self._f1 is not None:  # one point: pre-bound buffers
            x1, u1, p1, o1 = self._buf1
            x1[:] = X[0]
            u1[:] = np.ravel(U)[: self.n_u]
            p1[:] = np.ravel(P)[: self.n_p]
            self._f1()
            return o1[None, :].copy()
        out = np.empty_like(X)
        self.kern.f(X, self._rows(U, n, self.n_u), self._rows(P, n, self.n_p), out)
        return out

    def jac(self, X: np.ndarray, U: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Exact Jacobians df/dx of N rows, (N, n_x, n_x)."""
        X = np.ascontiguousarray(np.atleast_2d(X), dtype=float)
        n = X.shape[0]
        U2, P2 = self._rows(U, n, self.n_u), self._rows(P, n, self.n_p)
        if self.local is None:
            jf = self.model.f_and_dfdx
            return np.stack([np.asarray(jf(X[k], U2[k], P2[k])[1]) for k in range(n)])
        if self._jrows is not None:
            A = np.empty((n, self.n_x, self.n_x))
            work, iw, w = self._jwork
            if self._jrows(n, X.ctypes.data, U2.ctypes.data, P2.ctypes.data,
                           U2.shape[1] if U2.shape[0] == n else 0,
                           P2.shape[1] if P2.shape[0] == n else 0, A.ctypes.data,
                           work.ctypes.data, iw.ctypes.data, w.ctypes.data):
                raise RuntimeError("compiled Jacobian failed")
            return A
        nzx = np.empty((n, self._nnz[0]))
        nzs = np.empty((n, self._nnz[1]))
        if self._raw is not None:
            self._raw.bind_batch([X, U2, P2], [nzx, nzs])()
        else:
            fm = self._fn.map(n) if n > 1 else self._fn
            Yx, Ys = fm(X.T, U2.T, P2.T)
            nzx[...] = np.asarray(Yx.nonzeros()).reshape(n, -1) if n == 1 else \
                _map_nonzeros(Yx, n, self._nnz[0])
            nzs[...] = np.asarray(Ys.nonzeros()).reshape(n, -1) if n == 1 else \
                _map_nonzeros(Ys, n, self._nnz[1])
        ny, nx = self._n_y, self.n_x
        # ∂y/∂s L row by row from the nonzeros (sorted by row): sums of scaled rows of L,
        # no BLAS call (its threads cost more than these small products)
        terms = nzs[:, self._ys_order, None] * self._L_rows[None]  # (n, nnz, nx)
        Dx = np.zeros((n, ny, nx))
        Dx[:, self._ys_urows] = np.add.reduceat(terms, self._ys_starts, axis=1)
        Dx[:, self._yx[0], self._yx[1]] += nzx
        # B (sparse: identities and the force maps) on all rows in one product
        A = self._B @ np.ascontiguousarray(Dx.transpose(1, 0, 2)).reshape(ny, n * nx)
        return np.ascontiguousarray(np.asarray(A).reshape(nx, n, nx).transpose(1, 0, 2))

    def f_and_jac_columns(self, Xc: np.ndarray, Uc: np.ndarray, Pc: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
        """``(f, J)`` of m columns in the layout of ``model.f_and_dfdx.map(m)``:
        f (n_x, m) and the Jacobians side by side, (n_x, m·n_x) (for
        :func:`plant.newton.batched_newton`)."""
        X = np.ascontiguousarray(np.asarray(Xc, dtype=float).T)
        U, P = np.asarray(Uc, dtype=float), np.asarray(Pc, dtype=float)
        m = X.shape[0]
        U = np.broadcast_to(U, (U.shape[0], m)).T if U.ndim == 2 else U
        P = np.broadcast_to(P, (P.shape[0], m)).T if P.ndim == 2 else P
        fx = self.f(X, U, P)
        J = self.jac(X, U, P)
        return fx.T, J.transpose(1, 0, 2).reshape(self.n_x, m * self.n_x)

    def jac_columns(self, Xc: np.ndarray, Uc: np.ndarray, Pc: np.ndarray) -> np.ndarray:
        """Jacobians of m columns side by side, (n_x, m·n_x) (the layout of
        ``model.jacobians.map(m)``'s first output)."""
        X = np.ascontiguousarray(np.asarray(Xc, dtype=float).T)
        U, P = np.asarray(Uc, dtype=float), np.asarray(Pc, dtype=float)
        m = X.shape[0]
        U = np.broadcast_to(U, (U.shape[0], m)).T if U.ndim == 2 else U
        P = np.broadcast_to(P, (P.shape[0], m)).T if P.ndim == 2 else P
        return self.jac(X, U, P).transpose(1, 0, 2).reshape(self.n_x, m * self.n_x)

    def outputs_columns(self, names: list[str], Xc: np.ndarray, Uc: np.ndarray,
                        Pc: np.ndarray) -> np.ndarray:
        """Outputs ``names`` of m columns, (len(names), m) (compiled output function)."""
        X = np.ascontiguousarray(np.asarray(Xc, dtype=float).T)
        U, P = np.asarray(Uc, dtype=float), np.asarray(Pc, dtype=float)
        m = X.shape[0]
        U = np.broadcast_to(U, (U.shape[0], m)).T if U.ndim == 2 else U
        P = np.broadcast_to(P, (P.shape[0], m)).T if P.ndim == 2 else P
        Y = self.kern.h(X, self._rows(U, m, self.n_u), self._rows(P, m, self.n_p))
        return Y[:, self.model.output_index(names)].T

    def f_columns(self, Xc: np.ndarray, Uc: np.ndarray, Pc: np.ndarray) -> np.ndarray:
        """f of m columns, (n_x, m) (the layout of ``model.f.map(m)``)."""
        X = np.ascontiguousarray(np.asarray(Xc, dtype=float).T)
        U, P = np.asarray(Uc, dtype=float), np.asarray(Pc, dtype=float)
        m = X.shape[0]
        U = np.broadcast_to(U, (U.shape[0], m)).T if U.ndim == 2 else U
        P = np.broadcast_to(P, (P.shape[0], m)).T if P.ndim == 2 else P
        return self.f(X, U, P).T


_ASSEMBLY_C = """
static const int mtb_jx_r[{nnzx}] = {{{jx_r}}};
static const int mtb_jx_c[{nnzx}] = {{{jx_c}}};
static const int mtb_js_r[{nnzs}] = {{{js_r}}};
static const int mtb_js_c[{nnzs}] = {{{js_c}}};
static const casadi_real mtb_L[{ns} * {nx}] = {{{L}}};
static const int mtb_L_lo[{ns}] = {{{lo}}};
static const int mtb_L_hi[{ns}] = {{{hi}}};
static const int mtb_B_ptr[{nx} + 1] = {{{bptr}}};
static const int mtb_B_idx[{nnzb}] = {{{bidx}}};
static const casadi_real mtb_B_val[{nnzb}] = {{{bval}}};

/* A[k] = B (dy/dx + dy/ds L) at row k (row-major n_x x n_x); work holds the nonzeros
   and D (n_y x n_x). */
CASADI_SYMBOL_EXPORT int mtb_jac_rows(int n, const casadi_real* X, const casadi_real* U,
    const casadi_real* P, long long su, long long sp, casadi_real* A, casadi_real* work,
    casadi_int* iw, casadi_real* w) {{
  const casadi_real* arg[{sz_arg}];
  casadi_real* res[{sz_res}];
  casadi_real *nzx = work, *nzs = work + {nnzx}, *D = work + {nnzx} + {nnzs};
  int k, i, j, r, q;
  for (i = 0; i < {sz_arg}; ++i) arg[i] = 0;
  for (i = 0; i < {sz_res}; ++i) res[i] = 0;
  for (k = 0; k < n; ++k) {{
    casadi_real* Ak = A + (long long) k * {nx} * {nx};
    arg[0] = X + (long long) k * {nx};
    arg[1] = U + k * su;
    arg[2] = P + k * sp;
    res[0] = nzx;
    res[1] = nzs;
    if ({name}(arg, res, iw, w, 0)) return 1;
    for (i = 0; i < {ny} * {nx}; ++i) D[i] = 0;
    for (i = 0; i < {nnzx}; ++i) D[mtb_jx_r[i] * {nx} + mtb_jx_c[i]] += nzx[i];
    for (i = 0; i < {nnzs}; ++i) {{
      const casadi_real v = nzs[i];
      const casadi_real* Lr = mtb_L + mtb_js_c[i] * {nx};
      casadi_real* Dr = D + mtb_js_r[i] * {nx};
      for (j = mtb_L_lo[mtb_js_c[i]]; j < mtb_L_hi[mtb_js_c[i]]; ++j) Dr[j] += v * Lr[j];
    }}
    for (r = 0; r < {nx}; ++r) {{
      casadi_real* Ar = Ak + r * {nx};
      for (j = 0; j < {nx}; ++j) Ar[j] = 0;
      for (q = mtb_B_ptr[r]; q < mtb_B_ptr[r + 1]; ++q) {{
        const casadi_real b = mtb_B_val[q];
        const casadi_real* Dr = D + mtb_B_idx[q] * {nx};
        for (j = 0; j < {nx}; ++j) Ar[j] += b * Dr[j];
      }}
    }}
  }}
  return 0;
}}
"""


def _map_nonzeros(M: ca.DM, n: int, nnz: int) -> np.ndarray:
    """Nonzeros of each of the n blocks of a mapped sparse output (horizontal concat)."""
    cols = M.size2() // n
    return np.stack([np.asarray(M[:, k * cols:(k + 1) * cols].nonzeros()) for k in range(n)])


@per_model
def evaluator(model: SymbolicModel) -> ModelEvaluator | None:
    """The (per-process cached) :class:`ModelEvaluator` of ``model``, or None if the
    model has no local form."""
    return ModelEvaluator(model) if local_form(model) is not None else None
