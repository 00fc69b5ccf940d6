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
from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca
import numpy as np

from plant.params import BrakeParams
from plant.symbolic import PARAM_NAMES, SymbolicModel, pack_params
from plant.symmetry import block_eigvals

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
        Threads of ``Function.map`` (1 = serial).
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
            self._maps[n] = (
                self._fn.map(n, "thread", self.threads) if self.threads > 1
                else self._fn.map(n)
            )
        return self._maps[n]

    def __call__(self, P: np.ndarray, u: float | np.ndarray) -> BatchResult:
        """Evaluate at the columns of ``P`` (n_p, N) with input(s) ``u`` (V)."""
        P = np.asarray(P, dtype=float)
        n = P.shape[1]
        U = np.broadcast_to(np.asarray(u, dtype=float).reshape(-1, 1)
                            if np.ndim(u) else np.full((1, 1), float(u)),
                            (self.model.n_inputs, n))
        xs, res, Af = self._mapped(n)(np.ascontiguousarray(U), P)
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
    **axes : array_like
        Grid axes, e.g. ``v=speeds, kappa=kappas``; the grid is their outer product in
        the given order (first axis slowest).

    Returns
    -------
    PatternMap
    """
    pats = patterns or lin.model.info["patterns"]
    names = list(axes)
    grids = np.meshgrid(*[np.asarray(axes[k], dtype=float) for k in names], indexing="ij")
    shape = grids[0].shape
    P = param_matrix(base, **{k: g.ravel() for k, g in zip(names, grids, strict=True)})
    res = lin(P, base.u_src)
    ev = block_eigvals(np.nan_to_num(res.A), lin.model.magnet_states, pats)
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
