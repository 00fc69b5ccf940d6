"""Modal tools for controller design on the flexible frame (``four-magnet``).

- :func:`modal_controllability`: PBH measure of the labelled frame modes (asym2, sym1,
  asym1 …) per input: the modal input gain ``|w^H b|`` of the left eigenvector ``w``
  normalised against the right eigenvector ``v`` (``w^H v = 1``) whose lateral
  amplitude at the outward endpiece A1 is 1 m. It is the rate (m/s) at which one unit of
  input (1 V, 1 bar) drives the mode's A1 amplitude: zero means uncontrollable (PBH),
  and gains of different inputs on one mode can be compared directly.
The full 93-state discrete Riccati equation of the frame (1 ms, Bryson frame rule of
controllers/lqr.py) is well conditioned (relative residual ~1e-11), so no modal
truncation is needed for the designs. Uses only the linearisation of the one symbolic
model (DESIGN.md §2).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from controllers.errors import DesignError
from controllers.linear_plant import LinearPlant
from plant.frame.linear_modes import frame_modes
from plant.units import BAR

__all__ = ["ModalGain", "input_unit", "modal_controllability"]


@dataclass(frozen=True)
class ModalGain:
    """PBH measure of one mode for one input set.

    Attributes
    ----------
    label : str
        Mode label (plant/frame/linear_modes.py).
    eigenvalue : complex
        Open-loop eigenvalue (1/s).
    freq_hz : float
        Damped frequency (Hz).
    gains : dict of str to float
        |w^H b_k| per input (m/s per input unit, see :func:`input_unit`), A1 amplitude
        normalisation.
    total : float
        Euclidean norm of the gains over the inputs (the gain of the best input
        pattern of unit norm).
    """

    label: str
    eigenvalue: complex
    freq_hz: float
    gains: dict[str, float]
    total: float

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        return {"label": self.label, "re": self.eigenvalue.real, "im": self.eigenvalue.imag,
                "freq_hz": self.freq_hz, "gains": self.gains, "total": self.total}


def input_unit(name: str) -> tuple[float, str]:
    """Unit (SI value, label) in which a modal gain of input ``name`` is reported."""
    if name.startswith("p_cmd") or name.startswith("p_cyl"):
        return BAR, "bar"
    if name.startswith("F_cyl"):
        return 1000.0, "kN"
    return 1.0, "V"


def modal_controllability(plant: LinearPlant, inputs: Sequence[str],
                          labels: Sequence[str] = ("asym2", "sym1", "asym1"),
                          combinations: Mapping[str, Mapping[str, float]] | None = None,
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
    combinations : mapping, optional
        Named input patterns ``{name: {input: coefficient}}`` whose gains
        ``|w^H sum_k c_k b_k|`` are added to ``gains`` under ``name`` (not to ``total``),
        e.g. the loop-voltage difference ``{"diff": {"u_cmd_AB": 1, "u_cmd_CD": -1}}``
        of a plant with one converter per loop.

    Returns
    -------
    dict of str to ModalGain
    """
    if plant.model.info.get("family") != "frame":
        raise DesignError(f"modal_controllability needs a four-magnet frame plant, got "
                          f"{plant.model.name!r}")
    combinations = dict(combinations or {})
    bad = [n for n in inputs if n not in plant.input_names]
    bad += [n for c in combinations.values() for n in c if n not in plant.input_names]
    if bad:
        raise DesignError(f"inputs {bad} are not inputs of {plant.model.name!r} "
                          f"({', '.join(plant.input_names)})")
    A = np.asarray(plant.sys.A)
    B = np.asarray(plant.sys.B)[:, [plant.input_names.index(n) for n in inputs]]
    B = B * np.array([input_unit(n)[0] for n in inputs])[None, :]
    B_all = np.asarray(plant.sys.B)
    B_comb = {name: sum(float(c) * input_unit(n)[0] * B_all[:, plant.input_names.index(n)]
                        for n, c in coef.items())
              for name, coef in combinations.items()}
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
        gains = dict(zip(inputs, g.tolist(), strict=True))
        gains.update({name: float(np.abs(w.conj() @ b)) for name, b in B_comb.items()})
        out[lbl] = ModalGain(lbl, complex(lam[k]), md.freq_hz, gains,
                             float(np.linalg.norm(g)))
    return out
