"""Labelled eigenmodes of the linearised ``four-magnet`` frame model.

:func:`frame_modes`: eigenvalues of the linearisation with mode labels from the mode
shapes (:func:`plant.frame.modes.label_modes`), ``real`` for real eigenvalues;
:func:`mode_nudge`: an initial perturbation along a labelled mode.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from plant.frame.geometry import MAGNETS
from plant.frame.modes import label_modes
from plant.model_info import frame_info
from plant.operating_point import OperatingPoint
from plant.symbolic import SymbolicModel, per_model

__all__ = [
    "F_MAX_LABEL",
    "FrameMode",
    "eig",
    "frame_modes",
    "label_eigen",
    "mode_by_label",
    "mode_nudge",
    "system_matrix",
]

#: Modes above this frequency (Hz) are contact / stiff-element modes, labelled ``other``.
F_MAX_LABEL = 60.0


@dataclass(frozen=True)
class FrameMode:
    """One eigenvalue of the linearised frame model with its label.

    Attributes
    ----------
    label : str
        ``lateral``, ``asym1``, ``sym1``, ``asym2``, …, ``real`` or ``other``.
    freq_hz : float
        Damped frequency Im λ / 2π (Hz), 0 for real eigenvalues.
    re, im : float
        Real part (1/s) and imaginary part (rad/s) of λ.
    pattern : tuple of float
        Own-side lateral motion (s_A, s_B, s_C, s_D) at the outward endpieces, max 1.
    lateral_share : float
        Kinetic-energy share of the magnets' lateral translation.
    """

    label: str
    freq_hz: float
    re: float
    im: float
    pattern: tuple[float, ...]
    lateral_share: float

    def as_dict(self) -> dict:
        """JSON-ready dict (stable keys: label, freq_hz, re, im, pattern)."""
        return {"label": self.label, "freq_hz": self.freq_hz, "re": self.re, "im": self.im,
                "pattern": list(self.pattern), "lateral_share": self.lateral_share}


@per_model
def _label_data(model: SymbolicModel) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, float]:
    """Per model (cached): n_q, the modal stiffness matrix, the lateral rows of the
    outward-endpiece and centroid maps, the magnet mass."""
    info = frame_info(model)
    T = info.maps
    return (info.n_q, np.diag(np.asarray(info.reduced.omega) ** 2),
            np.vstack([T[f"{j}1"][1] for j in MAGNETS]),
            np.vstack([T[f"{j}_c"][1] for j in MAGNETS]),
            float(info.frame_preset.geometry.magnet_mass))


def label_eigen(model: SymbolicModel, A: np.ndarray, lam: np.ndarray, V: np.ndarray,
                f_max: float) -> list[FrameMode]:
    """Labelled modes from the eigen-decomposition ``lam, V`` of the system matrix ``A``.

    Oscillatory pairs below ``f_max`` (Hz) are labelled from their shapes at the
    magnets' outward endpieces and centroids; real eigenvalues are ``real``, faster
    pairs ``other``.
    """
    nq, K, Y1r, Ycr, mj = _label_data(model)
    Ks = -(A[nq:2 * nq, :nq] + K)
    Ks = 0.5 * (Ks + Ks.T)
    osc = np.flatnonzero((lam.imag > 1e-6) & (lam.imag / (2 * np.pi) < f_max)).tolist()
    modes: list[FrameMode] = []
    if osc:
        Vq = V[:nq, osc]
        Y1c, Ycc = Y1r @ Vq, Ycr @ Vq
        both = np.vstack([Y1c, Ycc])
        ref = both[np.argmax(np.abs(both), axis=0), np.arange(len(osc))]
        ph = np.conj(ref) / np.maximum(np.abs(ref), 1e-300)
        Y1, Yc = (Y1c * ph).real, (Ycc * ph).real
        kin = np.sum(np.abs(Vq) ** 2, axis=0)
        lat = mj * np.sum(np.abs(Ycc) ** 2, axis=0) / np.maximum(kin, 1e-300)
        uf = np.einsum("ij,ij->j", Vq.conj(), K @ Vq).real
        us = np.einsum("ij,ij->j", Vq.conj(), Ks @ Vq).real
        strain = uf / np.maximum(np.abs(uf) + np.abs(us), 1e-300)
        f = lam[osc].imag / (2 * np.pi)
        infos = label_modes(f, Y1, Yc, lat, strain)
        for mi in infos:
            lv = lam[osc[mi.index]]
            modes.append(FrameMode(mi.label, mi.freq_hz, float(lv.real), float(lv.imag),
                                   mi.pattern, mi.lateral_share))
    re, im = lam.real.tolist(), lam.imag.tolist()
    two_pi = 2 * np.pi
    for i in range(len(lam)):
        if abs(im[i]) <= 1e-6:
            modes.append(FrameMode("real", 0.0, re[i], 0.0, (), 0.0))
        elif im[i] / two_pi >= f_max:
            modes.append(FrameMode("other", im[i] / two_pi, re[i], im[i], (), 0.0))
    return modes


def frame_modes(model: SymbolicModel, op: OperatingPoint, f_max: float = F_MAX_LABEL,
                A: np.ndarray | None = None) -> list[FrameMode]:
    """Labelled eigenvalues of the linearisation at ``op`` (one entry per pair, Im ≥ 0).

    Parameters
    ----------
    model : SymbolicModel
        A ``four-magnet`` model.
    op : OperatingPoint
        Steady state (:func:`frame_steady_state`).
    f_max : float
        Oscillatory modes above this frequency (Hz) are ``other`` (contact modes).
    A : array, optional
        System matrix if already computed.
    """
    if A is None:
        A = system_matrix(model, op)
    lam, V = eig(A)
    return label_eigen(model, A, lam, V, f_max)


_LWORK: dict[int, int] = {}


def eig(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and right eigenvectors of a real square matrix: ``scipy.linalg.eig``
    bit for bit (LAPACK ``dgeev`` with its optimal workspace, the same complex
    eigenvectors from the real pairs), without its per-call workspace query and
    validation (0.8 ms of 2.7 ms at the frame's 72 states, measured in
    experiments/benchmarks/frame_linear.py).

    Raises
    ------
    ValueError
        ``A`` is not finite.
    numpy.linalg.LinAlgError
        LAPACK did not converge.
    """
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if A.ndim != 2 or A.shape[1] != n:
        raise ValueError(f"expected a square matrix, got shape {A.shape}")
    if not np.isfinite(A).all():
        raise ValueError("array must not contain infs or NaNs")
    lwork = _LWORK.get(n)
    if lwork is None:
        work = lapack.dgeev_lwork(n, compute_vl=0, compute_vr=1)
        lwork = _LWORK[n] = max(int(work[0].real), 1)
    wr, wi, _, vr, info = lapack.dgeev(A, compute_vl=0, compute_vr=1, lwork=lwork)
    if info > 0:
        raise np.linalg.LinAlgError("eig algorithm did not converge")
    lam = wr + 1j * wi
    V = vr.astype(complex)
    pair = wi > 0
    pair[:-1] |= wi[1:] < 0  # as scipy.linalg.eig (a LAPACK ordering workaround)
    i = np.flatnonzero(pair)
    if i.size:
        V.imag[:, i] = vr[:, i + 1]
        V[:, i + 1] = np.conj(V[:, i])
    return lam, V


def system_matrix(model: SymbolicModel, op: OperatingPoint) -> np.ndarray:
    """The exact system matrix df/dx at ``op`` (compiled through the model's local form,
    :mod:`plant.evaluator`, where it has one; else the model's AD Jacobian)."""
    from plant.evaluator import evaluator

    ev = evaluator(model)
    if ev is not None:
        return ev.jac(op.x, op.u, op.p)[0]
    return np.asarray(model.jacobians(op.x, op.u, op.p)[0])


def mode_by_label(modes: Sequence[FrameMode], label: str) -> FrameMode | None:
    """The mode with ``label`` (None if absent)."""
    for m in modes:
        if m.label == label:
            return m
    return None


def mode_nudge(model: SymbolicModel, op: OperatingPoint, label: str = "asym2",
               amplitude: float = 1e-4) -> np.ndarray:
    """Displacement/velocity perturbation (length ``model.n_states``) along a mode.

    The real part of the labelled mode's eigenvector, phased and scaled so the lateral
    displacement of the outward endpiece A1 is ``amplitude`` (m); only the frame
    coordinates and rates are perturbed (fluxes and any actuator states stay at ``op``).
    The same construction as the braking manoeuvre's initial nudge
    (plant/frame/manoeuvre.py). Zero if the label is absent.
    """
    A = system_matrix(model, op)
    lam, V = np.linalg.eig(A)
    target = mode_by_label(frame_modes(model, op, A=A), label)
    dx = np.zeros(model.n_states)
    if target is None or amplitude == 0:
        return dx
    k = int(np.argmin(np.abs(lam - complex(target.re, target.im))))
    info = frame_info(model)
    nq, t_a1 = info.n_q, np.asarray(info.maps["A1"][1])
    vec = V[:, k]
    y = t_a1 @ vec[:nq]
    vec = (vec * np.conj(y) / abs(y)).real
    dx[: 2 * nq] = amplitude * vec[: 2 * nq] / abs(t_a1 @ vec[:nq])
    return dx
