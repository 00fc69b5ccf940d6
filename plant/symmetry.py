"""Symmetry-adapted analysis of multi-magnet models: sign patterns and quarter models.

A multi-magnet model whose magnets are equal and whose frame is symmetric (each magnet in
its own mirrored sign convention) has a linearisation that splits into one quarter model
per sign pattern of the magnets (docs/model_notes.md). With the orthonormal pattern matrix
H (rows h_k = s_k / |s_k|, s_k in {+1, -1}^n) and the magnet state groups of the model
(:attr:`plant.symbolic.SymbolicModel.magnet_states`, e.g. alpha, omega, phi per magnet),
the coordinates q = (H kron I_m) x turn the state matrix into

    A_q = T A T^T,   T = H kron I_m (after ordering x by magnet groups),

whose diagonal m x m blocks are the quarter models of the patterns. The off-diagonal
blocks vanish exactly when the symmetry holds; :func:`decompose` reports their size.

API (small, for the generic eigen labelling of :mod:`plant.stability` to call):

- ``patterns``: a dict name -> sign vector over the magnets (e.g.
  :func:`plant.lever4.four_magnet_patterns`, or ``model.info["sign_patterns"]``);
- :func:`symmetry_transform` -> orthogonal T;
- :func:`decompose` -> :class:`Decomposition` (blocks, eigenvalues per pattern, coupling);
- :func:`block_eigvals` -> stacked per-pattern eigenvalues of many state matrices;
- :func:`label_modes` -> pattern name of each eigenvector of the full model.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from plant.eigen import sign_patterns, symmetry_basis
from plant.errors import ModelError

__all__ = [
    "Decomposition",
    "block_eigvals",
    "decompose",
    "decompose_model",
    "default_patterns",
    "label_modes",
    "pattern_matrix",
    "symmetry_transform",
]

Patterns = Mapping[str, Sequence[float]]


def pattern_matrix(patterns: Patterns, tol: float = 1e-12) -> np.ndarray:
    """Orthonormal pattern matrix H (one row per pattern, one column per magnet).

    Raises
    ------
    ModelError
        If the patterns are not a complete orthogonal set of non-zero vectors.
    """
    names = list(patterns)
    S = np.asarray([patterns[k] for k in names], dtype=float)
    if S.ndim != 2 or S.shape[0] != S.shape[1]:
        raise ModelError(
            f"sign patterns {names} must be n vectors over n magnets; got shape {S.shape}"
        )
    norms = np.linalg.norm(S, axis=1)
    if np.any(norms == 0.0) or not np.all(np.isfinite(S)):
        raise ModelError(f"sign patterns must be finite and non-zero; got {S.tolist()}")
    H = S / norms[:, None]
    err = np.abs(H @ H.T - np.eye(len(H))).max()
    if err > tol:
        raise ModelError(
            f"sign patterns {dict(zip(names, S.tolist()))} are not orthogonal "
            f"(max |h_i . h_j| = {err:.3g})"
        )
    return H


def _groups(magnet_states: Sequence[Sequence[int]], n_states: int) -> np.ndarray:
    G = np.asarray(magnet_states, dtype=int)
    if G.ndim != 2 or G.size == 0:
        raise ModelError("model has no magnet state groups (magnet_states is empty)")
    if sorted(G.ravel().tolist()) != list(range(n_states)):
        raise ModelError(
            f"magnet_states {G.tolist()} must cover each of the {n_states} states exactly once"
        )
    return G


def symmetry_transform(
    magnet_states: Sequence[Sequence[int]], patterns: Patterns, n_states: int | None = None
) -> np.ndarray:
    """Orthogonal T with q = T x: q[k*m + i] = sum_j H[k, j] x[magnet_states[j][i]].

    The coordinates are those of :func:`plant.eigen.symmetry_basis` (the one
    implementation); here they must also be complete and orthogonal.

    Parameters
    ----------
    magnet_states : sequence of sequence of int
        For each magnet, the indices of its m states (same order for every magnet).
    patterns : dict of str to sign vector
        Named sign patterns over the magnets (complete and orthogonal).
    n_states : int, optional
        Number of states (default: all indices in ``magnet_states``).

    Returns
    -------
    numpy.ndarray
        n_states x n_states orthogonal matrix; pattern k owns rows k*m ... k*m + m - 1.
    """
    H = pattern_matrix(patterns)
    n = n_states if n_states is not None else int(np.max(magnet_states)) + 1
    G = _groups(magnet_states, n)
    if H.shape[1] != G.shape[0]:
        raise ModelError(
            f"{H.shape[1]}-magnet patterns do not fit a model with {G.shape[0]} magnets"
        )
    return symmetry_basis(n, G.tolist(), patterns).T


class Decomposition(NamedTuple):
    """Per-pattern quarter models of a state matrix.

    Attributes
    ----------
    blocks : dict of str to numpy.ndarray
        Pattern name -> m x m quarter-model state matrix.
    eigenvalues : dict of str to numpy.ndarray
        Pattern name -> its eigenvalues (1/s), sorted by decreasing real part.
    coupling : float
        Largest off-diagonal block entry relative to max |A| (0 for an exact split).
    transform : numpy.ndarray
        The orthogonal T (q = T x).
    """

    blocks: dict[str, np.ndarray]
    eigenvalues: dict[str, np.ndarray]
    coupling: float
    transform: np.ndarray


def decompose(
    A: np.ndarray, magnet_states: Sequence[Sequence[int]], patterns: Patterns
) -> Decomposition:
    """Split the state matrix ``A`` into per-pattern quarter models.

    Parameters
    ----------
    A : numpy.ndarray
        n x n state matrix of the full model.
    magnet_states : sequence of sequence of int
        Magnet state groups of the model.
    patterns : dict of str to sign vector
        Named sign patterns (complete, orthogonal).

    Returns
    -------
    Decomposition
    """
    A = np.asarray(A, dtype=float)
    T = symmetry_transform(magnet_states, patterns, A.shape[0])
    Aq = T @ A @ T.T
    m = len(magnet_states[0])
    blocks, eigs = {}, {}
    mask = np.zeros_like(Aq, dtype=bool)
    for k, name in enumerate(patterns):
        sl = slice(k * m, (k + 1) * m)
        blocks[name] = Aq[sl, sl].copy()
        ev = np.linalg.eigvals(blocks[name])
        eigs[name] = ev[np.argsort(-ev.real, kind="stable")]
        mask[sl, sl] = True
    scale = max(np.abs(A).max(), 1e-300)
    coupling = float(np.abs(np.where(mask, 0.0, Aq)).max() / scale)
    return Decomposition(blocks, eigs, coupling, T)


def block_eigvals(
    A: np.ndarray, magnet_states: Sequence[Sequence[int]], patterns: Patterns
) -> np.ndarray:
    """Eigenvalues of the per-pattern blocks of many state matrices at once.

    Parameters
    ----------
    A : numpy.ndarray
        Stack of state matrices, shape (..., n, n).
    magnet_states, patterns
        As for :func:`decompose`.

    Returns
    -------
    numpy.ndarray
        Complex array of shape (..., n_patterns, m): the eigenvalues of each pattern's
        quarter model (numpy order). Exact only if the symmetry holds (check with
        :func:`decompose` on a sample).
    """
    A = np.asarray(A, dtype=float)
    T = symmetry_transform(magnet_states, patterns, A.shape[-1])
    Aq = T @ A @ T.T
    n_pat, m = len(patterns), len(magnet_states[0])
    idx = np.arange(n_pat)
    shape = (*A.shape[:-2], n_pat, m, n_pat, m)
    blocks = Aq.reshape(shape)[..., idx, :, idx, :]
    # advanced indexing moves the pattern axis to the front
    blocks = np.moveaxis(blocks, 0, -3)
    return np.linalg.eigvals(blocks)


def label_modes(
    vectors: np.ndarray, magnet_states: Sequence[Sequence[int]], patterns: Patterns
) -> tuple[list[str], np.ndarray]:
    """Label eigenvectors of the full model by the sign pattern they belong to.

    Parameters
    ----------
    vectors : numpy.ndarray
        n x r right eigenvectors (columns).
    magnet_states, patterns
        As for :func:`decompose`.

    Returns
    -------
    labels : list of str
        Pattern of largest participation for each column.
    participation : numpy.ndarray
        r x n_patterns array: share of |q|^2 in each pattern's coordinates (rows sum to 1).
    """
    V = np.asarray(vectors)
    T = symmetry_transform(magnet_states, patterns, V.shape[0])
    Q = T @ V
    m = len(magnet_states[0])
    n_pat = len(patterns)
    w = (np.abs(Q) ** 2).reshape(n_pat, m, -1).sum(axis=1).T
    w = w / np.maximum(w.sum(axis=1, keepdims=True), 1e-300)
    names = list(patterns)
    return [names[i] for i in np.argmax(w, axis=1)], w


def default_patterns(model) -> dict[str, tuple[int, ...]]:
    """Sign patterns of a model: those of :func:`plant.eigen.sign_patterns`.

    ``model.info["sign_patterns"]`` wins; otherwise the defaults by the number of magnets
    (single model ``oscillatory`` (+); double models ``symmetric`` (+,+) and ``asymmetric``
    (+,-) in the mirrored convention of (3.4)/(3.5)).

    Raises
    ------
    ModelError
        For a model with no patterns in its info and no default for its magnet count.
    """
    return sign_patterns(model)


def decompose_model(model, op, patterns: Patterns | None = None) -> Decomposition:
    """Decompose the linearisation of ``model`` at the operating point ``op``.

    Parameters
    ----------
    model : SymbolicModel
        A multi-magnet model with ``magnet_states``.
    op : OperatingPoint
        Steady state (see :func:`plant.operating_point.find_steady_state`).
    patterns : dict of str to sign vector, optional
        Default: :func:`default_patterns`.
    """
    from plant.linearize import linear_matrices

    A = linear_matrices(model, op).A
    return decompose(A, model.magnet_states, patterns or default_patterns(model))
