"""Modal reduction of the frame and supported-mode analysis.

Two bases (option ``basis``):

- ``"free-interface"``: the 6 rigid-body modes and the first ``n_modes`` elastic modes of
  the free–free frame;
- ``"craig-bampton"``: static constraint modes of boundary coordinates (default: the
  contact points j1, j2, jZG in y and z and the stops in x and y) plus ``n_modes``
  fixed-interface normal modes (Craig & Bampton, AIAA J. 6(7), 1968). The boundary
  coordinates are point/direction functionals, so offset points are handled exactly.

Either basis is finally orthogonalised on the free frame, so the generalised coordinates
``q`` are mass-normalised modal coordinates of the reduced free frame (first six: rigid
body), ``M_r = I``, ``K_r = diag(ω²)`` and the modal damping ``C_r = diag(2·D·ω)``
(Table 5.3: D = 0.01). Contacts, stops and magnetic forces act on the frame only through
:meth:`ReducedFrame.point_map` (6 × n_q numpy matrices), e.g. in casadi
``u_A1 = ReducedFrame.point_map("A1") @ q``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg as sla

from plant.frame._validate import check_range
from plant.frame.assembly import FrameModel, massless_condensation, rigid_body_modes
from plant.frame.geometry import MAGNETS
from plant.frame.modes import ModeInfo, label_modes
from plant.frame.supports import support_stiffness

__all__ = [
    "DEFAULT_BOUNDARY",
    "RIGID_MAGNET_BOUNDARY",
    "ReducedFrame",
    "convergence_study",
    "default_boundary",
    "full_modes",
    "reduce_frame",
    "supported_modes",
]

_STOPS: tuple[tuple[str, str], ...] = (
    ("stop_A", "x"), ("stop_A", "y"), ("stop_C", "x"), ("stop_C", "y"),
)

#: Craig–Bampton boundary coordinates of a frame with elastic magnet segments:
#: (point, direction), all contact points in y and z plus the stops in x and y (28).
DEFAULT_BOUNDARY: tuple[tuple[str, str], ...] = (
    *((f"{j}{c}", d) for j in MAGNETS for c in ("1", "2", "ZG") for d in ("y", "z")),
    *_STOPS,
)

#: Boundary coordinates of a frame with rigid magnets (the default): the endpieces j1, j2
#: in y and z (jZG moves with them: its coordinates would be dependent) plus the stops (20).
RIGID_MAGNET_BOUNDARY: tuple[tuple[str, str], ...] = (
    *((f"{j}{c}", d) for j in MAGNETS for c in ("1", "2") for d in ("y", "z")),
    *_STOPS,
)


def default_boundary(model: FrameModel) -> tuple[tuple[str, str], ...]:
    """Default Craig–Bampton boundary of ``model`` (rigid or elastic magnets)."""
    return RIGID_MAGNET_BOUNDARY if model.sections.magnet is None else DEFAULT_BOUNDARY

_BASES = ("free-interface", "craig-bampton")


@dataclass(frozen=True, eq=False)
class ReducedFrame:
    """Reduced frame in mass-normalised modal coordinates.

    Attributes
    ----------
    model : FrameModel
        Full model it was reduced from.
    basis_kind : str
        ``"free-interface"`` or ``"craig-bampton"``.
    Phi : numpy.ndarray
        Reduction basis, physical DoFs = ``Phi @ q``, shape (n_dof, n_q).
    M, K, C : numpy.ndarray
        Reduced mass (identity), stiffness and modal damping, shape (n_q, n_q).
    omega : numpy.ndarray
        Free-frame natural angular frequencies of the coordinates (rad/s), 0 for rigid.
    damping_ratio : float
        Modal damping ratio D (−).
    """

    model: FrameModel
    basis_kind: str
    Phi: np.ndarray
    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    omega: np.ndarray
    damping_ratio: float

    @property
    def n_q(self) -> int:
        """Number of generalised coordinates."""
        return self.Phi.shape[1]

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """Names ``q_rb1…q_rb6, q_e1…`` of the generalised coordinates."""
        n_rb = int(np.sum(self.omega == 0.0))
        return tuple(f"q_rb{i + 1}" for i in range(n_rb)) + tuple(
            f"q_e{i + 1}" for i in range(self.n_q - n_rb)
        )

    def point_map(self, name: str) -> np.ndarray:
        """6 × n_q map from q (or q̇) to ``[u; θ]`` (or velocities) of a named point."""
        return self.model.point_map(name) @ self.Phi

    def point_maps(self, names: Sequence[str]) -> dict[str, np.ndarray]:
        """``{name: point_map(name)}`` for several points (6 × n_q each)."""
        return {n: self.point_map(n) for n in names}

    def direction_map(self, name: str, direction: str | np.ndarray) -> np.ndarray:
        """Row (n_q,) mapping q to the displacement of a point along a direction."""
        return self.model.direction_map(name, direction) @ self.Phi

    def support_stiffness(self, springs: list[tuple[str, str, float]]) -> np.ndarray:
        """Reduced stiffness (n_q × n_q) of grounded point springs."""
        rows = [(self.direction_map(p, d), k) for p, d, k in springs]
        Ks = np.zeros((self.n_q, self.n_q))
        for r, k in rows:
            Ks += k * np.outer(r, r)
        return Ks


def _modal(K: np.ndarray, M: np.ndarray, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    K = 0.5 * (K + K.T)
    M = 0.5 * (M + M.T)
    sel = None if n is None else (0, min(n, K.shape[0]) - 1)
    w2, V = sla.eigh(K, M, subset_by_index=sel)
    return w2, V


def _rigid_clean(w2: np.ndarray, n_rb: int) -> np.ndarray:
    w = np.sqrt(np.clip(w2, 0.0, None))
    w[:n_rb] = 0.0
    return w


@lru_cache(maxsize=64)
def _reduce_cached(
    model: FrameModel,
    basis: str,
    n_modes: int,
    damping_ratio: float,
    boundary: tuple[tuple[str, str], ...],
) -> ReducedFrame:
    K, M = np.asarray(model.K), np.asarray(model.M)
    T = massless_condensation(K, M)
    Kc, Mc = T.T @ K @ T, T.T @ M @ T
    if basis == "free-interface":
        w2, V = _modal(Kc, Mc, 6 + n_modes)
        B = T @ V
    else:
        Cb = np.vstack([model.direction_map(p, d) for p, d in boundary])
        nb = Cb.shape[0]
        if np.linalg.matrix_rank(Cb @ rigid_body_modes(model), tol=1e-9) < 6 or \
                np.linalg.matrix_rank(Cb, tol=1e-9) < nb:
            raise ValueError(
                "craig-bampton boundary does not fix the rigid-body motions of the frame or "
                "contains dependent coordinates; add x/y/z coordinates at separate points"
            )
        kkt = np.block([[K, Cb.T], [Cb, np.zeros((nb, nb))]])
        rhs = np.vstack([np.zeros((K.shape[0], nb)), np.eye(nb)])
        try:
            Psi = np.linalg.solve(kkt, rhs)[: K.shape[0]]
        except np.linalg.LinAlgError:
            raise ValueError(
                "craig-bampton boundary does not fix the rigid-body motions of the frame or "
                "contains dependent coordinates; add x/y/z coordinates at separate points"
            ) from None
        Z = sla.null_space(Cb @ T)
        parts = [Psi]
        if n_modes > 0:
            _, Vf = _modal(Z.T @ Kc @ Z, Z.T @ Mc @ Z, n_modes)
            parts.append(T @ (Z @ Vf))
        B0 = np.hstack(parts)
        w2, V = _modal(B0.T @ K @ B0, B0.T @ M @ B0)
        B = B0 @ V
    n_rb = 6
    omega = _rigid_clean(w2, n_rb)
    Mr = np.eye(B.shape[1])
    Kr = np.diag(omega**2)
    Cr = np.diag(2.0 * damping_ratio * omega)
    for a in (B, Mr, Kr, Cr, omega):
        a.setflags(write=False)
    return ReducedFrame(model, basis, B, Mr, Kr, Cr, omega, damping_ratio)


def reduce_frame(
    model: FrameModel,
    basis: str = "craig-bampton",
    n_modes: int = 12,
    damping_ratio: float = 0.01,
    boundary: Sequence[tuple[str, str]] | None = None,
) -> ReducedFrame:
    """Reduce the frame to rigid-body motions plus elastic modes (cached).

    Parameters
    ----------
    model : FrameModel
        Assembled frame.
    basis : {"craig-bampton", "free-interface"}
        Reduction basis.
    n_modes : int
        Elastic free-interface modes, or fixed-interface modes for Craig–Bampton, ≥ 0.
    damping_ratio : float
        Modal damping ratio D of the elastic coordinates, [0, 1). Table 5.3: 0.01.
    boundary : sequence of (str, str), optional
        Craig–Bampton boundary coordinates ``(point, "x"|"y"|"z")``; default
        :func:`default_boundary` (20 with rigid magnets, 28 with elastic ones).

    Returns
    -------
    ReducedFrame
        With ``n_q = 6 + n_modes`` (free-interface) or ``len(boundary) + n_modes``.
    """
    if basis not in _BASES:
        raise ValueError(f"basis = {basis!r} must be one of {_BASES}")
    if not (isinstance(n_modes, int) and 0 <= n_modes <= 500):
        raise ValueError(f"n_modes = {n_modes!r} must be an integer in [0, 500]")
    check_range("reduce_frame", "damping_ratio", damping_ratio, 0.0, 0.999, lo_open=False)
    if boundary is None:
        boundary = default_boundary(model)
    bnd = tuple((str(p), str(d)) for p, d in boundary)
    for p, _ in bnd:
        model.point_map(p)  # raises KeyError for unknown points
    return _reduce_cached(model, basis, n_modes, float(damping_ratio), bnd)


def _labelled(
    model: FrameModel,
    B: np.ndarray,
    K_frame: np.ndarray,
    K_sup: np.ndarray,
    M: np.ndarray,
    n: int,
) -> list[ModeInfo]:
    w2, V = _modal(K_frame + K_sup, M, n)
    X = B @ V
    f = np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)
    Y1 = np.vstack([model.direction_map(f"{j}1", "y") for j in MAGNETS]) @ X
    Yc = np.vstack([model.direction_map(f"{j}_c", "y") for j in MAGNETS]) @ X
    mj = model.geometry.magnet_mass
    kin = np.einsum("ij,ij->j", V, M @ V)
    lat = mj * np.sum(Yc**2, axis=0) / kin
    uf = np.einsum("ij,ij->j", V, K_frame @ V)
    us = np.einsum("ij,ij->j", V, K_sup @ V)
    strain = uf / np.maximum(uf + us, 1e-300)
    return label_modes(f, Y1, Yc, lat, strain)


def supported_modes(
    reduced: ReducedFrame, springs: list[tuple[str, str, float]], n: int = 12
) -> list[ModeInfo]:
    """Labelled modes of the reduced frame on grounded springs.

    Parameters
    ----------
    reduced : ReducedFrame
        Reduced frame.
    springs : list of (str, str, float)
        Springs, e.g. :meth:`~plant.frame.supports.BrakingSupports.springs`.
    n : int
        Number of lowest modes to return.
    """
    Ks = reduced.support_stiffness(springs)
    return _labelled(reduced.model, reduced.Phi, np.asarray(reduced.K), Ks,
                     np.asarray(reduced.M), n)


def full_modes(
    model: FrameModel, springs: list[tuple[str, str, float]], n: int = 12
) -> list[ModeInfo]:
    """Labelled modes of the unreduced frame on grounded springs (reference solution)."""
    K = np.asarray(model.K)
    Ks = support_stiffness(model, springs)
    T = massless_condensation(K + Ks, np.asarray(model.M))
    return _labelled(model, T, T.T @ K @ T, T.T @ Ks @ T, T.T @ model.M @ T, n)


def convergence_study(
    model: FrameModel,
    springs: list[tuple[str, str, float]],
    basis: str = "craig-bampton",
    n_modes_list: Sequence[int] = (0, 4, 8, 12, 16, 24),
    labels: Sequence[str] = ("lateral", "asym1", "sym1", "asym2"),
) -> list[dict[str, float]]:
    """Frequencies of the labelled modes against the number of modes.

    Parameters
    ----------
    model : FrameModel
        Assembled frame.
    springs : list of (str, str, float)
        Supports of the state studied (e.g. braking state).
    basis : str
        Reduction basis, see :func:`reduce_frame`.
    n_modes_list : sequence of int
        Mode counts to try, increasing.
    labels : sequence of str
        Mode labels of interest.

    Returns
    -------
    list of dict
        One row per mode count: ``n_modes``, ``n_q``, ``f_<label>`` (Hz, NaN if the label
        is missing), ``max_rel_change`` against the previous row and ``max_rel_err``
        against the unreduced model.
    """
    ref = {m.label: m.freq_hz for m in full_modes(model, springs, 30)}
    rows: list[dict[str, float]] = []
    prev: dict[str, float] | None = None
    for n in n_modes_list:
        red = reduce_frame(model, basis, n)
        got = {m.label: m.freq_hz for m in supported_modes(red, springs, 30)}
        row: dict[str, float] = {"n_modes": float(n), "n_q": float(red.n_q)}
        for lab in labels:
            row[f"f_{lab}"] = got.get(lab, float("nan"))
        rel = [abs(row[f"f_{lab}"] / prev[f"f_{lab}"] - 1.0) for lab in labels] if prev else [
            float("nan")]
        row["max_rel_change"] = float(np.max(rel)) if prev else float("nan")
        row["max_rel_err"] = float(np.max([abs(row[f"f_{lab}"] / ref.get(lab, np.nan) - 1.0)
                                           for lab in labels]))
        rows.append(row)
        prev = row
    return rows
