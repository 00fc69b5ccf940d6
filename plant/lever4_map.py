"""Vectorised steady state + linearisation + eigenvalues over many operating points.

One casadi function per model takes (u, p) to the steady state (a fixed number of
unrolled Newton steps from the model's guess, with the exact AD Jacobian), the residual
and the state matrix A = df/dx there; ``Function.map`` evaluates it over the columns of a
parameter matrix. Eigenvalues are taken with numpy on the stacked matrices: either per
sign-pattern block (:func:`plant.symmetry.block_eigvals`, exact for the symmetric
multi-magnet models) or of the full matrices.

This is the speed path for large studies (DESIGN.md §6 "Two fidelity levels"); its
results equal :func:`plant.operating_point.find_steady_state` +
:func:`plant.linearize.linear_matrices` point by point (tests/test_lever4.py). It
follows the same idea as the generic ``plant/batch.py`` of the stability work and can be
replaced by it.

With ``jit=True`` the function is compiled to C (casadi's shell compiler, needs a C
compiler; about 3 s once per model and process) and runs about 8x faster than casadi's
virtual machine; without a compiler it falls back to the virtual machine.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from itertools import pairwise
from typing import NamedTuple

import casadi as ca
import numpy as np

from plant.params import BrakeParams
from plant.symbolic import PARAM_NAMES, SymbolicModel, pack_params
from plant.symmetry import block_eigvals, symmetry_transform

__all__ = [
    "BatchLinearizer",
    "BatchResult",
    "PatternMap",
    "param_matrix",
    "pattern_map",
]


class BatchResult(NamedTuple):
    """Steady states and state matrices of many operating points.

    Attributes
    ----------
    x : numpy.ndarray
        (N, n_states) steady states.
    A : numpy.ndarray
        (N, n_states, n_states) state matrices.
    residual : numpy.ndarray
        (N,) max-norm of f at the returned state; points above the tolerance are not
        steady states (their A is set to NaN).
    """

    x: np.ndarray
    A: np.ndarray
    residual: np.ndarray


def param_matrix(base: BrakeParams, **axes: np.ndarray) -> np.ndarray:
    """Packed parameter matrix (n_p, N) with the named fields replaced column-wise.

    Parameters
    ----------
    base : BrakeParams
        Parameters of every column (validated once).
    **axes : array_like
        Field name -> values (all the same length N), e.g. ``v=..., kappa=...``.
        Each value set is validated by building one BrakeParams with its extremes.
    """
    cols = {k: np.ravel(np.asarray(v, dtype=float)) for k, v in axes.items()}
    lengths = {len(v) for v in cols.values()}
    if len(lengths) > 1:
        raise ValueError(f"param_matrix: axes have different lengths {sorted(lengths)}")
    n = lengths.pop() if lengths else 1
    for k, v in cols.items():  # range checks through the dataclass validation
        base.replace(**{k: float(v.min())})
        base.replace(**{k: float(v.max())})
    P = np.tile(pack_params(base)[:, None], (1, n))
    for k, v in cols.items():
        P[PARAM_NAMES.index(k)] = v
    return P


@dataclass
class BatchLinearizer:
    """Steady state + state matrix of ``model`` over parameter columns.

    Parameters
    ----------
    model : SymbolicModel
        The model (any; the Newton start is its own guess).
    newton_steps : int
        Unrolled Newton steps from the guess (6 converge to round-off for the lever
        models over 1-100 km/h).
    jit : bool
        Compile the function to C (falls back to the virtual machine on failure).
    threads : int
        Threads (1 = serial); the columns are split into one mapped call per thread
        (casadi releases the GIL during evaluation).
    tol : float
        Residual (max |f|) above which a point is marked as failed.
    """

    model: SymbolicModel
    newton_steps: int = 6
    jit: bool = False
    threads: int = 1
    tol: float = 1e-8

    def __post_init__(self) -> None:
        m = self.model
        fJ = ca.Function("fJ", [m.x, m.u, m.p], [m.xdot, ca.jacobian(m.xdot, m.x)])
        xk = m.guess
        for _ in range(self.newton_steps):
            fk, Jk = fJ(xk, m.u, m.p)
            xk = xk - ca.solve(Jk, fk)
        fk, Jk = fJ(xk, m.u, m.p)
        outs = [xk, ca.norm_inf(fk), ca.reshape(Jk, -1, 1)]
        self._fn = None
        if self.jit:
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    self._fn = ca.Function(
                        "ss_lin", [m.u, m.p], outs,
                        {"jit": True, "compiler": "shell",
                         "jit_options": {"flags": ["-O1"], "verbose": False}},
                    )
            except RuntimeError:
                self._fn = None
        if self._fn is None:
            self._fn = ca.Function("ss_lin", [m.u, m.p], outs)
        self._maps: dict[int, ca.Function] = {}

    def _mapped(self, n: int) -> ca.Function:
        if n not in self._maps:
            self._maps[n] = self._fn.map(n)
        return self._maps[n]

    def _evaluate(self, U: np.ndarray, P: np.ndarray):
        n = P.shape[1]
        k = min(self.threads, n)
        if k <= 1:
            return [np.asarray(v) for v in self._mapped(n)(U, P)]
        # casadi releases the GIL while it evaluates: one mapped call per thread
        edges = np.linspace(0, n, k + 1).astype(int)
        chunks = [(U[:, a:b], P[:, a:b]) for a, b in pairwise(edges) if b > a]
        with ThreadPoolExecutor(len(chunks)) as ex:
            parts = list(ex.map(lambda c: self._mapped(c[1].shape[1])(*c), chunks))
        return [np.hstack([np.asarray(p[i]) for p in parts]) for i in range(3)]

    def __call__(self, P: np.ndarray, u: float | np.ndarray) -> BatchResult:
        """Evaluate at the columns of ``P`` (n_p, N) with input(s) ``u`` (V)."""
        P = np.ascontiguousarray(P, dtype=float)
        n = P.shape[1]
        U = np.ascontiguousarray(np.broadcast_to(
            np.asarray(u, dtype=float).reshape(-1, 1), (self.model.n_inputs, n)))
        xs, res, Af = self._evaluate(U, P)
        ns = self.model.n_states
        x = np.asarray(xs).T
        res = np.asarray(res).ravel()
        A = np.asarray(Af).T.reshape(n, ns, ns).transpose(0, 2, 1).copy()
        bad = ~(res <= self.tol)
        A[bad] = np.nan
        return BatchResult(x, A, res)


class PatternMap(NamedTuple):
    """Leading eigenvalue of each sign pattern over a parameter grid.

    Attributes
    ----------
    re : numpy.ndarray
        (..., n_patterns) largest real part of each pattern's eigenvalues (1/s).
    freq_hz : numpy.ndarray
        (..., n_patterns) |Im| / 2 pi of that eigenvalue (Hz).
    patterns : tuple of str
        Pattern names (last axis).
    residual : numpy.ndarray
        (...) steady-state residuals.
    """

    re: np.ndarray
    freq_hz: np.ndarray
    patterns: tuple[str, ...]
    residual: np.ndarray


def pattern_map(
    lin: BatchLinearizer,
    base: BrakeParams,
    patterns: Mapping[str, Sequence[float]] | None = None,
    method: str = "blocks",
    **axes: np.ndarray,
) -> PatternMap:
    """Per-pattern leading eigenvalues over a grid of named parameters.

    Parameters
    ----------
    lin : BatchLinearizer
        Compiled model.
    base : BrakeParams
        Parameters of every point.
    patterns : dict of str to sign vector, optional
        Default: ``lin.model.info["patterns"]``.
    method : {"blocks", "full"}
        ``blocks``: eigenvalues of the per-pattern quarter models (exact for symmetric
        models); ``full``: eigenvalues and eigenvectors of the full matrices, each
        eigenvalue assigned to the pattern of its eigenvector (works without symmetry).
    **axes : array_like
        Grid axes, e.g. ``v=speeds, kappa=kappas``; the grid is their outer product in
        the given order (first axis slowest).

    Returns
    -------
    PatternMap
    """
    if method not in ("blocks", "full"):
        raise ValueError(f"pattern_map: method {method!r}; expected 'blocks' or 'full'")
    pats = patterns or lin.model.info["patterns"]
    names = list(axes)
    grids = np.meshgrid(*[np.asarray(axes[k], dtype=float) for k in names], indexing="ij")
    shape = grids[0].shape
    P = param_matrix(base, **{k: g.ravel() for k, g in zip(names, grids, strict=True)})
    res = lin(P, base.u_src)
    A = np.nan_to_num(res.A)
    if method == "blocks":
        ev = block_eigvals(A, lin.model.magnet_states, pats)
    else:
        ev = _full_eigs_by_pattern(A, lin.model.magnet_states, pats)
    i = np.argmax(ev.real, axis=-1)
    lead = np.take_along_axis(ev, i[..., None], axis=-1)[..., 0]
    re = lead.real
    bad = ~(res.residual <= lin.tol)
    re[bad] = np.nan
    return PatternMap(
        re.reshape(*shape, len(pats)),
        (np.abs(lead.imag) / (2 * np.pi)).reshape(*shape, len(pats)),
        tuple(pats), res.residual.reshape(shape),
    )


def _full_eigs_by_pattern(A, magnet_states, patterns) -> np.ndarray:
    """(N, n_pat, m) eigenvalues of full matrices grouped by their eigenvectors' pattern.

    A pattern that gets fewer than m eigenvalues is padded with -inf.
    """
    w, V = np.linalg.eig(A)
    T = symmetry_transform(magnet_states, patterns, A.shape[-1])
    n_pat, m = len(patterns), len(magnet_states[0])
    Q = np.abs(T @ V) ** 2  # (N, n, n): rows pattern coordinates, columns modes
    weight = Q.reshape(*Q.shape[:-2], n_pat, m, Q.shape[-1]).sum(axis=-2)
    label = np.argmax(weight, axis=-2)  # (N, n)
    out = np.full((*A.shape[:-2], n_pat, m), -np.inf + 0j)
    order = np.argsort(label, axis=-1, kind="stable")
    w_sorted = np.take_along_axis(w, order, axis=-1)
    l_sorted = np.take_along_axis(label, order, axis=-1)
    for k in range(n_pat):
        sel = l_sorted == k
        cnt = sel.sum(axis=-1)
        for j in range(m):
            has = cnt > j
            first = np.argmax(sel, axis=-1) + j
            first = np.minimum(first, w.shape[-1] - 1)
            val = np.take_along_axis(w_sorted, first[..., None], axis=-1)[..., 0]
            out[..., k, j] = np.where(has, val, -np.inf)
    return out
