"""Automatic labelling of frame modes from the magnets' lateral motion.

Sign convention ("each side's own sign convention", docs/model_notes.md): the lateral motion of
magnet j is taken at its *outward endpiece* j1 (the end at the track rod, which carries a
magnetic circuit and the dominant lateral slip of the 28 Hz mode) and counted positive
*outward* from the track centre, i.e. ``s = (y_A1, y_B1, −y_C1, −y_D1)`` with global y to
the left. (Measured at the centroids instead, the racking mode and the thesis' 2nd
asymmetric mode — front and rear track rods bent oppositely, Fig. 2.13 — would both read
(+,−,−,+); at j1 they read (+,−,−,+) and (+,+,−,−) as the lever model says.) The
symmetry test uses j1 and the centroids together. Then

- ``asym`` (left/right asymmetric, both sides move the same global way): s_C ≈ −s_A,
  s_D ≈ −s_B;
- ``sym`` (mirror symmetric about the track centre plane): s_C ≈ s_A, s_D ≈ s_B;
- pattern (+,−,−,+) (front and rear opposite) is the 1st asymmetric mode ``asym1``
  (the racking mode of the frame); pattern (+,+,−,−) (front = rear) is the 2nd
  asymmetric ``asym2`` if the frame deforms, and the ``lateral`` rigid-body mode if the
  frame's strain energy is a small share of the mode's potential energy;
- further asymmetric modes are ``asym3``, ``asym4``, … and symmetric modes ``sym1``,
  ``sym2``, … in order of frequency; modes with little magnet lateral motion or no clear
  symmetry are ``other``, and so are unrestrained rigid-body modes (f < 0.05 Hz).

The labels are designed for the braking state (lateral rigid-body mode pinned by the
magnetic centring, stops closed in x). With the front corners held laterally (thesis 2.3
FE conditions) the racking mode has j1 ≈ 0 at the front magnets and its label is not
reliable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ModeInfo", "label_modes", "lateral_pattern"]


@dataclass(frozen=True)
class ModeInfo:
    """One labelled mode.

    Attributes
    ----------
    label : str
        ``lateral``, ``asym1``, ``sym1``, ``asym2``, …, or ``other``.
    freq_hz : float
        Undamped natural frequency (Hz).
    pattern : tuple of float
        Own-convention lateral magnet motion (s_A, s_B, s_C, s_D), max |s| = 1.
    lateral_share : float
        Share of the kinetic energy in the magnets' lateral translation (−).
    strain_share : float
        Share of the potential energy stored in the frame (vs the supports) (−).
    index : int
        Index of the mode in the input ordering.
    """

    label: str
    freq_hz: float
    pattern: tuple[float, ...]
    lateral_share: float
    strain_share: float
    index: int


def lateral_pattern(y_global: np.ndarray) -> np.ndarray:
    """Own-side pattern ``(y_A, y_B, −y_C, −y_D)`` from global lateral motions (A, B, C, D)."""
    y = np.asarray(y_global, float)
    if y.shape[0] != 4:
        raise ValueError(f"y_global must have 4 rows (A, B, C, D), got shape {y.shape}")
    return y * np.array([1.0, 1.0, -1.0, -1.0]).reshape((4,) + (1,) * (y.ndim - 1))


def label_modes(
    freq_hz: np.ndarray,
    y_magnets: np.ndarray,
    y_centroids: np.ndarray,
    lateral_share: np.ndarray,
    strain_share: np.ndarray,
    *,
    min_lateral_share: float = 0.02,
    symmetry_tol: float = 0.35,
    rigid_strain_share: float = 0.25,
) -> list[ModeInfo]:
    """Label modes from the magnets' lateral motion.

    Parameters
    ----------
    freq_hz : numpy.ndarray
        Frequencies (Hz), shape (n,).
    y_magnets : numpy.ndarray
        Global lateral displacement of the outward endpieces A1, B1, C1, D1, shape (4, n).
    y_centroids : numpy.ndarray
        Global lateral displacement of the magnet centroids, shape (4, n).
    lateral_share : numpy.ndarray
        Kinetic-energy share of magnet lateral translation per mode, shape (n,).
    strain_share : numpy.ndarray
        Frame strain-energy share of the potential energy per mode, shape (n,).
    min_lateral_share : float
        Below this share a mode is ``other``.
    symmetry_tol : float
        Relative residual allowed for the left/right symmetry test.
    rigid_strain_share : float
        A (+,+,−,−) mode below this strain share is the ``lateral`` rigid-body mode.

    Returns
    -------
    list of ModeInfo
        In order of increasing frequency.
    """
    f = np.asarray(freq_hz, float)
    s_all = lateral_pattern(np.asarray(y_magnets, float))
    c_all = lateral_pattern(np.asarray(y_centroids, float))
    order = np.argsort(f)
    out: list[ModeInfo] = []
    have_lateral = have_a1 = have_a2 = False
    n_asym_extra, n_sym = 2, 0
    # left/right residuals of every mode at once: left (s_A, s_B, c_A, c_B) against
    # right (s_C, s_D, c_C, c_D), relative to the norm of all eight
    left = np.vstack([s_all[:2], c_all[:2]])
    right = np.vstack([s_all[2:], c_all[2:]])
    nrm_all = np.sqrt(np.sum(s_all**2, axis=0) + np.sum(c_all**2, axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        asym_all = np.sqrt(np.sum((left + right) ** 2, axis=0)) / nrm_all
        sym_all = np.sqrt(np.sum((left - right) ** 2, axis=0)) / nrm_all
    smax_all = np.max(np.abs(s_all), axis=0) if s_all.size else np.zeros(0)
    cmax_all = np.max(np.abs(c_all), axis=0) if c_all.size else np.zeros(0)
    lat_all = np.asarray(lateral_share, float)
    strain_all = np.asarray(strain_share, float)
    for i in order.tolist():
        s = s_all[:, i]
        smax = float(smax_all[i])
        pat = tuple((s / smax if smax > 0 else s).tolist())
        label = "other"
        if f[i] >= 0.05 and lat_all[i] >= min_lateral_share and smax > 0:
            c = c_all[:, i]
            asym_res, sym_res = float(asym_all[i]), float(sym_all[i])
            if asym_res < symmetry_tol and asym_res < sym_res:
                cmax = float(cmax_all[i])
                ref = pat if max(abs(pat[0]), abs(pat[1])) > 0.2 * cmax / smax \
                    else tuple((c / cmax).tolist())
                same = ref[0] * ref[1] > 0
                if same and not have_lateral and strain_all[i] < rigid_strain_share:
                    label, have_lateral = "lateral", True
                elif same and not have_a2:
                    label, have_a2 = "asym2", True
                elif not same and not have_a1:
                    label, have_a1 = "asym1", True
                else:
                    n_asym_extra += 1
                    label = f"asym{n_asym_extra}"
            elif sym_res < symmetry_tol:
                n_sym += 1
                label = f"sym{n_sym}"
        out.append(ModeInfo(label, float(f[i]), pat, float(lat_all[i]),
                            float(strain_all[i]), int(i)))
    return out
