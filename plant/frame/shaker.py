"""The thesis' shaker / FE case (2.3) and its bending-moment mode identification.

Thesis 2.3: the FE modal analysis and the shaker test that found the asymmetric modes at
8 Hz and 28 Hz had *no magnetic forces* ("any magnetic forces between the magnet and the
rail are neglected"), the pole shoes vertically constrained but free to slide (the brake
on an inclined plane), and the mechanical stops fixed in x and y. The modes were told
apart by bending moments about z (Fig. 2.15): at both frequencies the left and right
connecting beams bend in phase opposition; at 8 Hz the right-eccentric moments of the
front and rear track rods are in phase, at 28 Hz in phase opposition. The braking-state
frequencies of the multibody model (λ3 = 18 Hz, λ4 = 28 Hz, 6.2.2) and of the vehicle
tests (28.5 Hz, 2.2) belong to a different case: magnets on, stops in contact in x only
(lateral clearance, 1.1).

:func:`shaker_supports` builds that case on the linear supports of
:mod:`plant.frame.supports`; :func:`identify_modes` applies the thesis' criterion to the
unreduced frame (curvature dθ_z/ds of the beam elements ∝ M_z).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from plant.frame.assembly import FrameModel, massless_condensation
from plant.frame.supports import BrakingSupports, support_stiffness

__all__ = [
    "SHAKER_K_STOP",
    "ShakerMode",
    "identify_modes",
    "member_curvature",
    "shaker_frequencies",
    "shaker_supports",
]

#: Stop stiffness (N/m) of the shaker case in x and y (the stops are "fixed"; 5e7 is the
#: model's stop stiffness, rigid stops 1e10 change the 8-Hz-type mode by < 0.1 %).
SHAKER_K_STOP = 5e7


def shaker_supports(k_stop: float = SHAKER_K_STOP, k_contact: float = 2e8) -> BrakingSupports:
    """Supports of the thesis' shaker / FE case: no magnets, pole shoes vertically
    constrained (contact springs at j1, j2, jZG), stops fixed in x and y."""
    return BrakingSupports(k_contact=k_contact, k_centring=0.0, k_stop_x=k_stop,
                           k_stop_y=k_stop)


@dataclass(frozen=True)
class ShakerMode:
    """One mode with the thesis' bending-moment reading.

    Attributes
    ----------
    freq_hz : float
        Frequency (Hz).
    asymmetric : bool
        Left and right connecting beams bend in phase opposition (each in its own
        mirrored sign convention, as strain gauges on the outer faces read them).
    rods_in_phase : bool
        Right-eccentric moments of the front and rear track rods in phase (the thesis'
        8 Hz type) rather than opposite (its 28 Hz type).
    """

    freq_hz: float
    asymmetric: bool
    rods_in_phase: bool

    @property
    def thesis_type(self) -> str:
        """``"8 Hz type"``, ``"28 Hz type"`` or ``"symmetric"``."""
        if not self.asymmetric:
            return "symmetric"
        return "8 Hz type" if self.rods_in_phase else "28 Hz type"


def member_curvature(model: FrameModel, x: np.ndarray, prefix: str, axis: int):
    """Bending curvature about z (1/m per unit mode amplitude, ∝ M_z) at the element
    midpoints of the member whose nodes start with ``prefix``, along ``axis`` (0 = x for
    the connecting beams, 1 = y for the track rods); returns (s, kappa), s in m."""
    idx = [k for k, n in enumerate(model.node_names) if n.startswith(prefix)]
    s = model.node_xyz[idx, axis]
    order = np.argsort(s)
    idx, s = [idx[k] for k in order], s[order]
    th = x.reshape(-1, 6)[idx, 5]
    return 0.5 * (s[1:] + s[:-1]), np.diff(th) / np.diff(s)


def identify_modes(model: FrameModel, springs: list[tuple[str, str, float]],
                   n: int = 8) -> list[ShakerMode]:
    """Lowest ``n`` modes of the unreduced frame on ``springs``, read as in Fig. 2.15."""
    K = np.asarray(model.K) + support_stiffness(model, springs)
    T = massless_condensation(K, np.asarray(model.M))
    w2, V = sla.eigh(T.T @ K @ T, T.T @ model.M @ T, subset_by_index=(0, n - 1))
    X = T @ V
    y_ecc = 0.5 * (model.geometry.rail_y - model.geometry.stop_lever)
    out = []
    for k in range(n):
        _, kl = member_curvature(model, X[:, k], "beam_L", 0)
        _, kr = member_curvature(model, X[:, k], "beam_R", 0)
        asym = kl[len(kl) // 2] * (-kr[len(kr) // 2]) < 0
        ecc = []
        for rod in ("rod_front", "rod_rear"):
            yy, kk = member_curvature(model, X[:, k], rod, 1)
            ecc.append(kk[np.argmin(np.abs(yy + y_ecc))])
        out.append(ShakerMode(float(np.sqrt(max(w2[k], 0.0)) / (2 * np.pi)), bool(asym),
                              bool(ecc[0] * ecc[1] > 0)))
    return out


def shaker_frequencies(model: FrameModel, k_stop: float = SHAKER_K_STOP) -> dict[str, float]:
    """First 8-Hz-type and 28-Hz-type asymmetric and first symmetric shaker modes (Hz)."""
    modes = identify_modes(model, shaker_supports(k_stop).springs(), 10)
    out: dict[str, float] = {}
    for m in modes:
        out.setdefault(m.thesis_type, m.freq_hz)
    return {"asym_8hz_type": out.get("8 Hz type", float("nan")),
            "asym_28hz_type": out.get("28 Hz type", float("nan")),
            "sym": out.get("symmetric", float("nan"))}
