"""Vectorised steady state + linearisation + eigenvalues over many operating points.

One casadi function per model takes (u, p) to the steady state (a fixed number of
unrolled Newton steps from the model's guess, with the exact AD Jacobian), the residual
and the state matrix A = df/dx there; ``Function.map`` evaluates it over the columns of a
parameter matrix. Eigenvalues are taken with numpy on the stacked matrices: either per
sign-pattern block (:func:`plant.symmetry.block_eigvals`, exact for the symmetric
multi-magnet models) or of the full matrices.

This is the speed path for large studies (docs/model_notes.md); its
results equal :func:`plant.operating_point.find_steady_state` +
:func:`plant.linearize.linear_matrices` point by point (tests/test_lever4.py). The
unrolled Newton iteration and the AD Jacobian are those of
:func:`plant.batch.batch_function`; this module adds what makes it several times faster
than :func:`plant.batch.batch_linearize` on lever maps (experiments/benchmarks/
lever4_map.py: 53 000 vs 8 300 points/s on a 100 x 100 map): the per-pattern blocks
computed inside the casadi function, JIT also for small maps, and threads.

With ``jit=True`` the function is compiled to C (:mod:`plant.compiled`: once per model
structure, cached on disk; ``MTBCTL_COMPILE=0`` switches it off) and runs about 8x
faster than casadi's virtual machine; without a compiler it falls back to the virtual
machine.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from itertools import pairwise
from typing import Any, NamedTuple

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from plant import compiled
from plant.batch import batch_function
from plant.eigen import sign_patterns
from plant.newton import damped_newton
from plant.params import BrakeParams
from plant.symbolic import PARAM_NAMES, SymbolicModel, pack_params
from plant.symmetry import block_eigvals, symmetry_transform

__all__ = [
    "BatchLinearizer",
    "BatchResult",
    "PatternMap",
    "param_matrix",
    "pattern_map",
    "unstable_bands",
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
        steady states (their A and blocks are set to NaN).
    blocks : numpy.ndarray or None
        (N, n_patterns, m, m) per-pattern quarter models (diagonal blocks of T A T^T),
        computed inside the casadi function when the linearizer has ``patterns``.
    """

    x: np.ndarray
    A: np.ndarray | None
    residual: np.ndarray
    blocks: np.ndarray | None = None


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
    patterns : dict of str to sign vector, optional
        If given, the per-pattern blocks of T A T^T are computed inside the casadi
        function (:func:`plant.symmetry.symmetry_transform`) and returned as
        ``BatchResult.blocks``.
    full : bool
        Return the full state matrices (``False`` with ``patterns`` saves the transfer
        of n^2 numbers per point).
    fallback : bool
        Redo points whose residual exceeds ``tol`` with the damped Newton iteration of
        :func:`plant.newton.damped_newton`; points that still fail get NaN.
    """

    model: SymbolicModel
    newton_steps: int = 6
    jit: bool = False
    threads: int = 1
    tol: float = 1e-8
    patterns: Mapping[str, Sequence[float]] | None = None
    full: bool = True
    fallback: bool = True

    def __post_init__(self) -> None:
        m = self.model
        if not self.full and self.patterns is None:
            raise ValueError("BatchLinearizer: full=False needs patterns (nothing to return)")
        # the unrolled Newton iteration and the AD Jacobian are plant.batch's; only the
        # outputs used here enter this function (SX graphs keep what the outputs need)
        ns = m.n_states
        xk, _step, res_k, a_rows, _b = batch_function(m, self.newton_steps)(m.u, m.p)
        Jk = ca.reshape(a_rows, ns, ns).T  # batch_function flattens A row by row
        outs = [xk, res_k]
        if self.full:
            outs.append(ca.reshape(Jk, -1, 1))
        self._n_pat = self._m = 0
        if self.patterns is not None:
            T = ca.DM(symmetry_transform(m.magnet_states, self.patterns, m.n_states))
            Jq = T @ Jk @ T.T
            self._n_pat, self._m = len(self.patterns), len(m.magnet_states[0])
            mm = self._m
            outs.append(ca.vertcat(*[
                ca.reshape(Jq[k * mm:(k + 1) * mm, k * mm:(k + 1) * mm], -1, 1)
                for k in range(self._n_pat)
            ]))
        self._fn = ca.Function("ss_lin", [m.u, m.p], outs)
        if self.jit:
            self._fn = compiled.compile_function(self._fn, "ss_lin")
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
            parts: list[Any] = list(ex.map(lambda c: self._mapped(c[1].shape[1])(*c), chunks))
        return [np.hstack([np.asarray(p[i]) for p in parts]) for i in range(len(parts[0]))]

    def __call__(self, P: np.ndarray, u: float | np.ndarray) -> BatchResult:
        """Evaluate at the columns of ``P`` (n_p, N) with input(s) ``u`` (V)."""
        P = np.ascontiguousarray(P, dtype=float)
        n = P.shape[1]
        U = np.ascontiguousarray(np.broadcast_to(
            np.asarray(u, dtype=float).reshape(-1, 1), (self.model.n_inputs, n)))
        outs = self._evaluate(U, P)
        ns = self.model.n_states
        x = np.asarray(outs[0]).T
        res = np.asarray(outs[1]).ravel()
        A = blocks = None
        if self.full:
            A = np.asarray(outs[2]).T.reshape(n, ns, ns).transpose(0, 2, 1).copy()
        if self.patterns is not None:
            k, mm = self._n_pat, self._m
            blocks = np.asarray(outs[-1]).T.reshape(n, k, mm, mm).transpose(0, 1, 3, 2).copy()
        if self.fallback:
            self._redo(np.flatnonzero(~(res <= self.tol)), U, P, x, res, A, blocks)
        bad = ~(res <= self.tol)
        for arr in (A, blocks):
            if arr is not None:
                arr[bad] = np.nan
        return BatchResult(x, A, res, blocks)

    def _redo(self, idx, U, P, x, res, A, blocks) -> None:
        """Damped Newton per point (plant.newton.damped_newton) where the
        unrolled iteration did not converge; results are written in place."""
        if idx.size == 0:
            return
        m = self.model
        T = (symmetry_transform(m.magnet_states, self.patterns, m.n_states)
             if self.patterns is not None else None)
        for i in idx:
            u_i, p_i = U[:, i], P[:, i]
            x0 = np.asarray(m.guess_fn(u_i, p_i)).ravel()
            r = damped_newton(m, x0, u_i, p_i)
            if not r.converged:
                continue
            xi = r.x
            fx, J = (np.asarray(v) for v in m.f_and_dfdx(xi, u_i, p_i))
            x[i], res[i] = xi, float(np.abs(fx).max())
            if A is not None:
                A[i] = J
            if T is not None:
                Jq = T @ J @ T.T
                mm = self._m
                for k in range(self._n_pat):
                    blocks[i, k] = Jq[k * mm:(k + 1) * mm, k * mm:(k + 1) * mm]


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
    **axes: ArrayLike,
) -> PatternMap:
    """Per-pattern leading eigenvalues over a grid of named parameters.

    Parameters
    ----------
    lin : BatchLinearizer
        Compiled model.
    base : BrakeParams
        Parameters of every point.
    patterns : dict of str to sign vector, optional
        Default: ``lin.model.info.sign_patterns``.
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
    if method == "full" and not lin.full:
        raise ValueError("pattern_map: method 'full' needs a linearizer with full=True")
    if method not in ("blocks", "full"):
        raise ValueError(f"pattern_map: method {method!r}; expected 'blocks' or 'full'")
    pats = patterns or sign_patterns(lin.model)
    names = list(axes)
    grids = np.meshgrid(*[np.asarray(axes[k], dtype=float) for k in names], indexing="ij")
    shape = grids[0].shape
    P = param_matrix(base, **{k: g.ravel() for k, g in zip(names, grids, strict=True)})
    res = lin(P, base.u_src)
    same = lin.patterns is not None and list(lin.patterns) == list(pats) and all(
        tuple(lin.patterns[k]) == tuple(pats[k]) for k in pats)
    if method == "blocks" and same and res.blocks is not None:
        ev = np.linalg.eigvals(np.nan_to_num(res.blocks))
    elif res.A is None:
        raise ValueError("pattern_map: the linearizer returns no full matrices (full=False)"
                         " and its patterns differ from the requested ones")
    elif method == "blocks":
        ev = block_eigvals(np.nan_to_num(res.A), lin.model.magnet_states, pats)
    else:
        ev = _full_eigs_by_pattern(np.nan_to_num(res.A), lin.model.magnet_states, pats)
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


def unstable_bands(speeds: np.ndarray, re: np.ndarray) -> list[tuple[float, float]]:
    """Contiguous bands of ``speeds`` where ``re > 0``, edges linearly interpolated.

    Parameters
    ----------
    speeds : numpy.ndarray
        Grid values (any unit, any order; e.g. km/h).
    re : numpy.ndarray
        Real parts at those values (1/s).

    Returns
    -------
    list of (float, float)
        Ascending (start, end) pairs rounded to 0.1; a band touching the grid end ends
        there.
    """
    order = np.argsort(speeds)
    v, r = speeds[order], re[order]
    bands, start = [], None
    for i in range(len(v)):
        if r[i] > 0 and start is None:
            start = v[0] if i == 0 else v[i - 1] + (v[i] - v[i - 1]) * (-r[i - 1]) / (
                r[i] - r[i - 1])
        if start is not None and (r[i] <= 0 or i == len(v) - 1):
            end = v[-1] if r[i] > 0 else v[i - 1] + (v[i] - v[i - 1]) * r[i - 1] / (
                r[i - 1] - r[i])
            bands.append((round(float(start), 1), round(float(end), 1)))
            start = None
    return bands
