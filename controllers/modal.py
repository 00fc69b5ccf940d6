"""Modal tools for controller design on the flexible frame (``four-magnet``).

- :func:`modal_controllability`: PBH measure of the labelled frame modes (asym2, sym1,
  asym1 …) per input: the modal input gain ``|w^H b|`` of the left eigenvector ``w``
  normalised against the right eigenvector ``v`` (``w^H v = 1``) whose lateral
  amplitude at the outward endpiece A1 is 1 m. It is the rate (m/s) at which one unit of
  input (1 V, 1 bar) drives the mode's A1 amplitude: zero means uncontrollable (PBH),
  and gains of different inputs on one mode can be compared directly.
- :func:`modal_truncation`: a reduced linear model (eigenvalues below a cutoff
  frequency plus the actuator states' real poles) for designs on which the full
  95-state Riccati equation is ill-conditioned.

Both use only the linearisation of the one symbolic model (DESIGN.md §2).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from controllers.errors import DesignError
from controllers.linear_plant import LinearPlant
from plant.frame.analysis import frame_modes
from plant.units import BAR

__all__ = ["ModalGain", "input_unit", "modal_controllability", "modal_truncation"]


@dataclass(frozen=True)
class ModalGain:
    """PBH measure of one mode for one input set.

    Attributes
    ----------
    label : str
        Mode label (plant/frame/analysis.py).
    eigenvalue : complex
        Open-loop eigenvalue (1/s).
    freq_hz : float
        Damped frequency (Hz).
    gains : dict of str to float
        |w^H b_k| per input (m/s per input unit, see :func:`input_unit`), A1 amplitude
        normalisation.
    total : float
        Euclidean norm of the gains over the inputs.
    cosine : float
        |w^H B| / (|w| |B|) on the weight-free, unit-scaled inputs (0 = uncontrollable);
        a scale-free companion of ``total``.
    """

    label: str
    eigenvalue: complex
    freq_hz: float
    gains: dict[str, float]
    total: float
    cosine: float

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {"label": self.label, "re": self.eigenvalue.real, "im": self.eigenvalue.imag,
                "freq_hz": self.freq_hz, "gains": self.gains, "total": self.total,
                "cosine": self.cosine}


def input_unit(name: str) -> tuple[float, str]:
    """Unit (SI value, label) in which a modal gain of input ``name`` is reported."""
    if name.startswith("p_cmd") or name.startswith("p_cyl"):
        return BAR, "bar"
    if name.startswith("F_cyl"):
        return 1000.0, "kN"
    return 1.0, "V"


def modal_controllability(plant: LinearPlant, inputs: Sequence[str],
                          labels: Sequence[str] = ("asym2", "sym1", "asym1")
                          ) -> dict[str, ModalGain]:
    """PBH measure of the labelled modes of a frame plant for the named inputs.

    Parameters
    ----------
    plant : LinearPlant
        Linearised (actuated) ``four-magnet`` model.
    inputs : sequence of str
        Input names (e.g. ``("u_cmd",)``, ``("p_cmd_A", …, "p_cmd_D")``).
    labels : sequence of str
        Mode labels to report (absent labels are skipped).

    Returns
    -------
    dict of str to ModalGain
    """
    if plant.model.info.get("family") != "frame":
        raise DesignError(f"modal_controllability needs a four-magnet frame plant, got "
                          f"{plant.model.name!r}")
    bad = [n for n in inputs if n not in plant.input_names]
    if bad:
        raise DesignError(f"inputs {bad} are not inputs of {plant.model.name!r} "
                          f"({', '.join(plant.input_names)})")
    A = np.asarray(plant.sys.A)
    B = np.asarray(plant.sys.B)[:, [plant.input_names.index(n) for n in inputs]]
    B = B * np.array([input_unit(n)[0] for n in inputs])[None, :]
    lam, W, V = sla.eig(A, left=True, right=True)
    modes = frame_modes(plant.model, plant.op, A=A)
    nq = plant.model.info["n_q"]
    t_a1 = np.asarray(plant.model.info["maps"]["A1"][1])
    out: dict[str, ModalGain] = {}
    for lbl in labels:
        md = next((m for m in modes if m.label == lbl), None)
        if md is None:
            continue
        k = int(np.argmin(np.abs(lam - complex(md.re, md.im))))
        v = V[:, k] / (t_a1 @ V[:nq, k])          # A1 lateral amplitude 1 m
        w = W[:, k] / np.conj(np.vdot(W[:, k], v))  # w^H v = 1
        g = np.abs(w.conj() @ B)
        cos = float(np.linalg.norm(w.conj() @ B)
                    / (np.linalg.norm(w) * max(np.linalg.norm(B), 1e-300)))
        out[lbl] = ModalGain(lbl, complex(lam[k]), md.freq_hz,
                             dict(zip(inputs, g.tolist(), strict=True)),
                             float(np.linalg.norm(g)), cos)
    return out


def modal_truncation(A: np.ndarray, B: np.ndarray, f_cut_hz: float = 60.0,
                     re_min: float = -2000.0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Real modal truncation of (A, B): keep eigenvalues with |Im| / 2π < ``f_cut_hz``
    and Re > ``re_min`` (fast contact/stiff-element poles are dropped).

    Returns
    -------
    (Ar, Br, T, Tl)
        Reduced real system z' = Ar z + Br u with x ≈ T z and z = Tl x (T: real and
        imaginary parts of the kept right eigenvectors; Tl: the matching left
        eigenvectors, Tl T = I).
    """
    lam, W, V = sla.eig(A, left=True, right=True)
    keep = [i for i in range(len(lam)) if abs(lam[i].imag) / (2 * np.pi) < f_cut_hz
            and lam[i].real > re_min and lam[i].imag >= -1e-9]
    cols, rows = [], []
    for i in keep:
        v, w = V[:, i], W[:, i]
        w = w / np.conj(np.vdot(w, v))
        if abs(lam[i].imag) <= 1e-9:
            cols.append(v.real / np.linalg.norm(v.real))
            rows.append(w.real * np.linalg.norm(v.real))
        else:
            cols += [v.real, v.imag]
            rows += [2 * w.real, 2 * w.imag]  # z1 - i z2 = 2 w^H x: x ≈ Re v z1 + Im v z2
    T = np.column_stack(cols)
    Tl = np.vstack(rows)
    Ar = Tl @ A @ T
    Br = Tl @ B
    return Ar.real, Br.real, T, Tl
