"""Eigenvalues labelled by mode shape: real, symmetric, asymmetric, ...

Labels come from symmetry-adapted coordinates. A model with N identical magnets lists,
per magnet, the indices of its states in one common order
(:attr:`plant.symbolic.SymbolicModel.magnet_states`). A *sign pattern* s (one ±1 per
magnet, e.g. (+, -) for the asymmetric mode of the double model) defines the coordinates
z_{s,k} = sum_j s_j x_{j,k} / sqrt(N) for each state kind k. With a complete set of
mutually orthogonal patterns this is an orthogonal transformation T; for a frame and a
netlist that are symmetric under the patterns, T A T^T is block diagonal with one block
per pattern, and the eigenvalues of each block carry that pattern's label. This labels
coinciding pairs right (the parallel double model with identical magnets has exactly
equal symmetric and asymmetric pairs, whose eigenvectors are an arbitrary mix).

When the blocks do not decouple (asymmetric parameters, incomplete patterns, states
outside the magnets), each eigenvector is projected onto the pattern subspaces and gets
the pattern that carries most of its norm (``method == "projection"``).

Complex eigenvalues are labelled with their pattern name; real ones ``"real"`` (the
pattern is kept in :attr:`Eigenvalue.pattern`). The one-magnet model has the single
pattern ``"oscillatory"``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from plant.errors import ModelError
from plant.model_info import LeverInfo
from plant.symbolic import SymbolicModel

__all__ = [
    "DEFAULT_PATTERNS",
    "REAL_TOL",
    "BatchLabels",
    "Eigenvalue",
    "LabelledEigenvalues",
    "SymmetryBasis",
    "damping_ratio",
    "e_is_complex",
    "frequency_hz",
    "label_eigenvalues",
    "label_eigenvalues_batch",
    "sign_patterns",
    "symmetry_basis",
]

DEFAULT_PATTERNS: dict[int, dict[str, tuple[int, ...]]] = {
    1: {"oscillatory": (1,)},
    2: {"symmetric": (1, 1), "asymmetric": (1, -1)},
    4: {
        "sym1": (1, 1, 1, 1),
        "sym2": (1, -1, 1, -1),
        "asym2": (1, 1, -1, -1),
        "asym1": (1, -1, -1, 1),
    },
}
"""Named sign patterns by number of magnets (four magnets: order A, B, C, D; docs/model_notes.md:
(+,+,-,-) is the 2nd asymmetric, (+,-,-,+) the 1st asymmetric mode)."""

REAL_TOL = 1e-9
"""|Im λ| <= REAL_TOL |λ| counts as real."""


def frequency_hz(lam) -> np.ndarray:
    """Damped frequency |Im λ| / (2π) (Hz)."""
    return np.abs(np.imag(lam)) / (2.0 * np.pi)


def damping_ratio(lam) -> np.ndarray:
    """Damping ratio ζ = -Re λ / |λ| (-); 1 for λ = 0 by convention (NaN-safe)."""
    lam = np.asarray(lam)
    mag = np.abs(lam)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(mag > 0, -np.real(lam) / np.where(mag > 0, mag, 1.0), 1.0)


def sign_patterns(model: SymbolicModel) -> dict[str, tuple[int, ...]]:
    """The named sign patterns of ``model``.

    ``model.info.sign_patterns`` wins; otherwise :data:`DEFAULT_PATTERNS` by the
    number of magnets.

    Raises
    ------
    ModelError
        If the model names no patterns and there is no default for its magnet count.
    """
    pats = model.info.sign_patterns if isinstance(model.info, LeverInfo) else None
    if pats:
        return {str(k): tuple(int(s) for s in v) for k, v in dict(pats).items()}
    n = max(1, len(model.magnet_states))
    if n not in DEFAULT_PATTERNS:
        raise ModelError(
            f"model {model.name!r} has {n} magnets and no sign patterns; set "
            "LeverInfo.sign_patterns = {name: (+1/-1 per magnet)}"
        )
    return dict(DEFAULT_PATTERNS[n])


@dataclass(frozen=True)
class SymmetryBasis:
    """Symmetry-adapted coordinates z = T x of a model.

    Attributes
    ----------
    names : tuple of str
        Pattern names, one per block.
    T : numpy.ndarray
        Rows of the pattern coordinates (n_blocks * n_kinds, n_states); orthonormal rows.
    blocks : tuple of numpy.ndarray
        Row indices of T belonging to each pattern.
    complete : bool
        True if T is square and orthogonal (every state covered, patterns complete).
    """

    names: tuple[str, ...]
    T: np.ndarray
    blocks: tuple[np.ndarray, ...]
    complete: bool


def symmetry_basis(
    n_states: int,
    magnet_states: Sequence[Sequence[int]],
    patterns: Mapping[str, Sequence[float]],
) -> SymmetryBasis:
    """Build the symmetry-adapted coordinates for ``patterns``.

    Parameters
    ----------
    n_states : int
        Number of states of the model.
    magnet_states : sequence of sequence of int
        Per magnet, its state indices in a common order (e.g. alpha, omega, phi).
    patterns : mapping of str to sequence of int
        Pattern name -> one sign (+1/-1) per magnet.

    Raises
    ------
    ModelError
        If a pattern has the wrong length or magnets have different numbers of states.
    """
    ms = [list(m) for m in magnet_states] or [list(range(n_states))]
    n_mag = len(ms)
    n_kind = len(ms[0])
    if any(len(m) != n_kind for m in ms):
        raise ModelError("every magnet must have the same number of states")
    names = tuple(patterns)
    rows, blocks = [], []
    for b, name in enumerate(names):
        s = np.asarray(patterns[name], dtype=float)
        if s.shape != (n_mag,):
            raise ModelError(
                f"sign pattern {name!r} has {s.size} entries; expected {n_mag} (one per magnet)"
            )
        for k in range(n_kind):
            r = np.zeros(n_states)
            for j in range(n_mag):
                r[ms[j][k]] = s[j]
            rows.append(r / np.linalg.norm(r))
        blocks.append(np.arange(b * n_kind, (b + 1) * n_kind))
    T = np.asarray(rows)
    complete = T.shape[0] == n_states and np.allclose(T @ T.T, np.eye(n_states), atol=1e-12)
    return SymmetryBasis(names, T, tuple(blocks), bool(complete))


def _basis(model: SymbolicModel, patterns=None) -> SymmetryBasis:
    return symmetry_basis(
        model.n_states, model.magnet_states, patterns or sign_patterns(model)
    )


@dataclass(frozen=True)
class Eigenvalue:
    """One labelled eigenvalue.

    Attributes
    ----------
    value : complex
        λ (1/s).
    label : str
        ``"real"`` for a real eigenvalue, else the pattern name (``symmetric`` ...).
    pattern : str
        Pattern whose subspace holds the eigenvector.
    purity : float
        Share of the eigenvector's norm in that subspace (1 for decoupled blocks).
    """

    value: complex
    label: str
    pattern: str
    purity: float = 1.0

    @property
    def freq_hz(self) -> float:
        """Damped frequency (Hz)."""
        return float(frequency_hz(self.value))

    @property
    def damping_ratio(self) -> float:
        """Damping ratio (-)."""
        return float(damping_ratio(self.value))

    def as_dict(self) -> dict:
        """JSON-ready dict: re, im, freq_hz, damping_ratio, label, pattern."""
        return {
            "re": float(self.value.real), "im": float(self.value.imag),
            "freq_hz": self.freq_hz, "damping_ratio": self.damping_ratio,
            "label": self.label, "pattern": self.pattern, "purity": float(self.purity),
        }


@dataclass(frozen=True)
class LabelledEigenvalues:
    """Eigenvalues of one matrix with labels.

    Attributes
    ----------
    eigenvalues : tuple of Eigenvalue
        Sorted by pattern order, then by descending real part, then descending Im.
    method : {"blocks", "projection"}
        How the labels were found.
    patterns : tuple of str
        The pattern names.
    """

    eigenvalues: tuple[Eigenvalue, ...]
    method: str
    patterns: tuple[str, ...]

    @property
    def values(self) -> np.ndarray:
        """The eigenvalues as a complex array."""
        return np.array([e.value for e in self.eigenvalues])

    def of(self, pattern: str, complex_only: bool = True) -> np.ndarray:
        """Eigenvalues of ``pattern`` (only the complex ones unless there are none)."""
        if pattern not in self.patterns:
            raise ModelError(
                f"mode {pattern!r} is unknown; this model's modes are {', '.join(self.patterns)}"
            )
        vals = [e.value for e in self.eigenvalues if e.pattern == pattern]
        if complex_only:
            cplx = [v for v in vals if e_is_complex(v)]
            if cplx:
                return np.array(cplx)
        return np.array(vals)

    def max_real(self, pattern: str | None = None) -> float:
        """Largest real part (of one pattern's oscillatory eigenvalues if given)."""
        vals = self.values if pattern is None else self.of(pattern)
        return float(np.max(vals.real))


def e_is_complex(lam: complex) -> bool:
    """True if λ is not real within :data:`REAL_TOL`."""
    return abs(lam.imag) > REAL_TOL * max(1.0, abs(lam))


def _offblock(Ap: np.ndarray, blocks) -> np.ndarray:
    """Max |off-block entry| / max |entry| over the last two axes."""
    mask = np.ones(Ap.shape[-2:], dtype=bool)
    for b in blocks:
        mask[np.ix_(b, b)] = False
    scale = np.max(np.abs(Ap), axis=(-2, -1))
    off = np.max(np.where(mask, np.abs(Ap), 0.0), axis=(-2, -1))
    return off / np.where(scale > 0, scale, 1.0)


def _sort_key(names):
    order = {n: i for i, n in enumerate(names)}
    return lambda e: (order[e.pattern], -e.value.real, -e.value.imag)


def label_eigenvalues(
    A: np.ndarray,
    model: SymbolicModel | None = None,
    *,
    patterns: Mapping[str, Sequence[int]] | None = None,
    magnet_states: Sequence[Sequence[int]] | None = None,
    tol: float = 1e-9,
) -> LabelledEigenvalues:
    """Eigenvalues of ``A`` labelled by symmetry pattern.

    Parameters
    ----------
    A : numpy.ndarray
        System matrix (n x n).
    model : SymbolicModel, optional
        Gives the magnet states and patterns (see :func:`sign_patterns`).
    patterns, magnet_states : optional
        Explicit patterns and magnet state indices (instead of / overriding ``model``).
    tol : float
        Largest relative off-block entry for the blocks to count as decoupled.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if magnet_states is None:
        magnet_states = model.magnet_states if model is not None else [list(range(n))]
    if patterns is None:
        patterns = sign_patterns(model) if model is not None else DEFAULT_PATTERNS[
            max(1, len(magnet_states))]
    basis = symmetry_basis(n, magnet_states, patterns)
    eigs: list[Eigenvalue] = []
    if basis.complete:
        Ap = basis.T @ A @ basis.T.T
        if _offblock(Ap, basis.blocks) <= tol:
            for name, b in zip(basis.names, basis.blocks):
                for lam in np.linalg.eigvals(Ap[np.ix_(b, b)]):
                    lam = complex(lam)
                    eigs.append(Eigenvalue(lam, name if e_is_complex(lam) else "real", name))
            eigs.sort(key=_sort_key(basis.names))
            return LabelledEigenvalues(tuple(eigs), "blocks", basis.names)
    lam, V = np.linalg.eig(A)
    W = _pattern_weights(basis, V)
    for i, l_i in enumerate(lam):
        k = int(np.argmax(W[:, i]))
        l_i = complex(l_i)
        name = basis.names[k]
        eigs.append(Eigenvalue(l_i, name if e_is_complex(l_i) else "real", name,
                               float(W[k, i] / max(W[:, i].sum(), 1e-300))))
    eigs.sort(key=_sort_key(basis.names))
    return LabelledEigenvalues(tuple(eigs), "projection", basis.names)


def _pattern_weights(basis: SymmetryBasis, V: np.ndarray) -> np.ndarray:
    """|T_b v|^2 per pattern block b and eigenvector column (..., n_blocks, n)."""
    Z = np.abs(basis.T @ V) ** 2
    return np.stack([Z[..., b, :].sum(axis=-2) for b in basis.blocks], axis=-2)


@dataclass(frozen=True)
class BatchLabels:
    """Labelled eigenvalues of many matrices.

    Attributes
    ----------
    values : numpy.ndarray
        Eigenvalues, shape (n_points, n_states), complex (NaN where the point failed).
    pattern : numpy.ndarray of int
        Pattern index of each eigenvalue, same shape.
    names : tuple of str
        Pattern names (index -> name).
    decoupled : numpy.ndarray of bool
        Points labelled from decoupled blocks (others by projection).
    """

    values: np.ndarray
    pattern: np.ndarray
    names: tuple[str, ...]
    decoupled: np.ndarray

    def max_real(self, pattern: str | None = None, complex_only: bool = True) -> np.ndarray:
        """Largest real part per point, of all eigenvalues or one pattern's.

        With ``complex_only`` the oscillatory eigenvalues of the pattern are used, and
        all of its eigenvalues at points where it has no complex one.
        """
        re = self.values.real
        if pattern is None:
            return np.max(re, axis=1)
        if pattern not in self.names:
            raise ModelError(
                f"mode {pattern!r} is unknown; this model's modes are {', '.join(self.names)}"
            )
        mine = self.pattern == self.names.index(pattern)
        cplx = np.abs(self.values.imag) > REAL_TOL * np.maximum(1.0, np.abs(self.values))
        sel = mine & cplx if complex_only else mine
        if complex_only:
            none = ~np.any(sel, axis=1)
            sel = np.where(none[:, None], mine, sel)
        return np.max(np.where(sel, re, -np.inf), axis=1)


def label_eigenvalues_batch(
    As: np.ndarray, model: SymbolicModel, tol: float = 1e-9
) -> BatchLabels:
    """Vectorised :func:`label_eigenvalues` over stacked matrices (n_points, n, n)."""
    As = np.asarray(As, dtype=float)
    npts, n, _ = As.shape
    basis = _basis(model)
    good = np.all(np.isfinite(As), axis=(1, 2))
    Asafe = np.where(good[:, None, None], As, 0.0)
    values = np.full((npts, n), np.nan + 0j)
    pattern = np.zeros((npts, n), dtype=int)
    decoupled = np.zeros(npts, dtype=bool)
    if basis.complete:
        identity = np.array_equal(basis.T, np.eye(n))
        Ap = Asafe if identity else basis.T @ Asafe @ basis.T.T
        decoupled = (_offblock(Ap, basis.blocks) <= tol) & good
        col = 0
        for k, b in enumerate(basis.blocks):
            blk = Ap if identity else Ap[:, b][:, :, b]
            values[:, col:col + len(b)] = np.linalg.eigvals(blk)
            pattern[:, col:col + len(b)] = k
            col += len(b)
    rest = np.flatnonzero(~decoupled & good)
    if rest.size:
        lam, V = np.linalg.eig(Asafe[rest])
        W = _pattern_weights(basis, V)
        values[rest] = lam
        pattern[rest] = np.argmax(W, axis=-2)
    values[~good] = np.nan
    return BatchLabels(values, pattern, basis.names, decoupled)
