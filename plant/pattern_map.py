"""Leading eigenvalue of each sign pattern of a multi-magnet model over a parameter grid.

The thin sign-pattern layer on top of the one batched lineariser
(:func:`plant.batch.batch_linearize`): the grid is a :func:`plant.grid.param_grid`, the
steady states and linearisations come from one mapped casadi call, and the eigenvalues
are taken per sign pattern (the mode families of docs/lever4.md: ``asym1``, ``sym1``,
``asym2``, ``sym2`` of the four-magnet lever; ``symmetric``/``asymmetric`` of the double
models), either

- ``blocks``: of the per-pattern quarter models, the diagonal blocks of T A T^T computed
  inside the casadi function (exact for the symmetric multi-magnet models), or
- ``full``: of the full matrices, each eigenvalue assigned to the pattern of its
  eigenvector (works without symmetry, slower).

Its results equal :func:`plant.operating_point.find_steady_state` +
:func:`plant.linearize.linear_matrices` point by point (tests/test_lever4.py);
experiments/benchmarks/lever4_map.py measures its speed. :func:`unstable_bands` turns a
curve of real parts into the speed bands of docs/lever4.md.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from plant.batch import batch_linearize
from plant.eigen import sign_patterns
from plant.grid import param_grid
from plant.params import BrakeParams
from plant.progress import ProgressFn
from plant.symbolic import SymbolicModel
from plant.symmetry import symmetry_transform

__all__ = ["PATTERN_NEWTON_STEPS", "PatternMap", "pattern_map", "unstable_bands"]

PATTERN_NEWTON_STEPS = 6
"""Unrolled Newton steps of :func:`pattern_map`. For the four-magnet lever models over
1-150 km/h and kappa 0-1, 6 steps from the model's guess leave a last relative step
below 1e-14 (5 steps: up to 6e-10, 4 steps: 5e-5); points that do not converge are
redone point by point."""


class PatternMap(NamedTuple):
    """Leading eigenvalue of each sign pattern over a parameter grid.

    Attributes
    ----------
    re : numpy.ndarray
        (..., n_patterns) largest real part of each pattern's eigenvalues (1/s); NaN
        where no steady state was found.
    freq_hz : numpy.ndarray
        (..., n_patterns) |Im| / 2 pi of that eigenvalue (Hz); NaN like ``re``.
    patterns : tuple of str
        Pattern names (last axis).
    residual : numpy.ndarray
        (...) steady-state residuals (infinity norm of f).
    ok : numpy.ndarray of bool
        (...) True where a steady state was found.
    """

    re: np.ndarray
    freq_hz: np.ndarray
    patterns: tuple[str, ...]
    residual: np.ndarray
    ok: np.ndarray


def pattern_map(
    model: SymbolicModel,
    base: BrakeParams,
    axes: Mapping[str, Sequence[float] | np.ndarray],
    *,
    patterns: Mapping[str, Sequence[float]] | None = None,
    method: str = "blocks",
    n_newton: int = PATTERN_NEWTON_STEPS,
    jit: bool | None = None,
    threads: int = 1,
    progress: ProgressFn | None = None,
) -> PatternMap:
    """Per-pattern leading eigenvalues over a grid of named parameters.

    Parameters
    ----------
    model : SymbolicModel
        A model with magnet states (e.g. :func:`plant.lever4.four_magnet_lever_model`).
    base : BrakeParams
        Parameters of every point.
    axes : mapping of str to array_like
        Grid axes, e.g. ``{"kappa": kappas, "v": speeds}`` (v in m/s); the grid is their
        outer product in the given order (first axis slowest), see
        :func:`plant.grid.param_grid`.
    patterns : dict of str to sign vector, optional
        Default: :func:`plant.eigen.sign_patterns` of the model.
    method : {"blocks", "full"}
        ``blocks``: eigenvalues of the per-pattern quarter models (exact for symmetric
        models); ``full``: eigenvalues and eigenvectors of the full matrices, each
        eigenvalue assigned to the pattern of its eigenvector (works without symmetry).
    n_newton, jit, threads, progress
        Passed to :func:`plant.batch.batch_linearize`.

    Returns
    -------
    PatternMap

    Raises
    ------
    ValueError
        Unknown ``method``.
    ParameterError
        Unknown axis names or values outside their ranges.
    """
    if method not in ("blocks", "full"):
        raise ValueError(f"pattern_map: method {method!r}; expected 'blocks' or 'full'")
    pats = dict(patterns) if patterns is not None else sign_patterns(model)
    grid = param_grid(base, axes)
    blocks = method == "blocks"
    res = batch_linearize(model, grid.P, grid=grid, n_newton=n_newton, jit=jit,
                          threads=threads, progress=progress,
                          patterns=pats if blocks else None, full=not blocks)
    if blocks:
        assert res.blocks is not None
        ev = np.linalg.eigvals(np.nan_to_num(res.blocks))
    else:
        ev = _full_eigs_by_pattern(np.nan_to_num(res.matrices()[0]), model.magnet_states,
                                   pats)
    i = np.argmax(ev.real, axis=-1)
    lead = np.take_along_axis(ev, i[..., None], axis=-1)[..., 0]
    re = lead.real.copy()
    freq = np.abs(lead.imag) / (2 * np.pi)
    re[~res.ok] = np.nan
    freq[~res.ok] = np.nan
    shape = grid.shape
    return PatternMap(re.reshape(*shape, len(pats)), freq.reshape(*shape, len(pats)),
                      tuple(pats), res.residual.reshape(shape), res.ok.reshape(shape))


def _full_eigs_by_pattern(A: np.ndarray, magnet_states: Sequence[Sequence[int]],
                          patterns: Mapping[str, Sequence[float]]) -> np.ndarray:
    """(N, n_pat, m) eigenvalues of full matrices grouped by their eigenvectors' pattern.

    A pattern that gets fewer than m eigenvalues is padded with -inf.
    """
    w, V = np.linalg.eig(A)
    T = symmetry_transform(magnet_states, dict(patterns), A.shape[-1])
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
