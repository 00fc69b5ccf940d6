"""Linear stability analysis of one operating point (thesis chapter 4), and the façade.

:func:`analyse` finds the steady state, linearises with the exact AD Jacobians, labels
the eigenvalues (:mod:`plant.eigen`), builds the characteristic polynomial, the Stodola
check and all Hurwitz minors (:mod:`plant.criteria`), and reads the thesis coefficients
and criteria off the AD matrix. The sweeps live in :mod:`plant.borders`,
:mod:`plant.rootlocus` and :mod:`plant.maps`; they are re-exported here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant.atomic_io import to_jsonable
from plant.borders import Border, find_borders
from plant.criteria import (
    HurwitzMinors,
    block_coefficients,
    characteristic_polynomial,
    hurwitz_minors_exact,
    monotone_criterion,
    oscillatory_criterion,
    stodola,
    thesis_coefficients,
    thesis_criteria,
)
from plant.eigen import LabelledEigenvalues, label_eigenvalues
from plant.errors import ModelError
from plant.linearize import linear_matrices
from plant.maps import StabilityMap, stability_map
from plant.operating_point import OperatingPoint, find_steady_state
from plant.params import BrakeParams
from plant.rootlocus import RootLocus, root_locus
from plant.symbolic import SymbolicModel

__all__ = [
    "Border",
    "RootLocus",
    "StabilityMap",
    "StabilityReport",
    "analyse",
    "find_borders",
    "root_locus",
    "stability_map",
]


@dataclass(frozen=True)
class StabilityReport:
    """Linear stability of one operating point.

    Attributes
    ----------
    model_name : str
    op : OperatingPoint
        The steady state.
    A, B : numpy.ndarray
        AD Jacobians at ``op``.
    eigen : LabelledEigenvalues
        Labelled eigenvalues.
    polynomial : numpy.ndarray
        Characteristic polynomial [1, a1, ..., an].
    hurwitz_minors : numpy.ndarray
        H_1 ... H_n as float64 (``±inf`` where they exceed the float range, e.g. beyond
        about H_13 of the 72-state four-magnet model).
    stodola : bool
        All polynomial coefficients positive.
    coefficients : dict of str to float
        Thesis coefficients (empty for non-lever models).
    criteria : dict of str to float
        Thesis ``monotone`` and ``oscillatory`` criteria.
    mode_criteria : dict
        Pattern -> {monotone, oscillatory} from each pattern block.
    hurwitz : HurwitzMinors or None
        Sign and log10 magnitude of every minor (from the eigenvalues, in
        extended precision: :func:`plant.criteria.hurwitz_minors_exact`).
    """

    model_name: str
    op: OperatingPoint
    A: np.ndarray
    B: np.ndarray
    eigen: LabelledEigenvalues
    polynomial: np.ndarray
    hurwitz_minors: np.ndarray
    stodola: bool
    coefficients: dict
    criteria: dict
    mode_criteria: dict
    hurwitz: HurwitzMinors | None = None

    @property
    def stable(self) -> bool:
        """True if every eigenvalue has a negative real part."""
        return bool(np.max(self.eigen.values.real) < 0)

    def as_dict(self) -> dict:
        """The documented JSON schema of ``mtbctl eig`` (see docs/stability.md).

        Strict JSON: non-finite numbers are ``null`` (``hurwitz_minors`` beyond
        ``hurwitz.finite_order``, polynomial coefficients beyond the float range);
        ``hurwitz`` holds the sign and log10|H_k| of every minor.
        """
        hz = self.hurwitz or HurwitzMinors(np.sign(self.hurwitz_minors).astype(int),
                                           np.log10(np.abs(self.hurwitz_minors)))
        return to_jsonable({
            "model": self.model_name,
            "steady_state": self.op.as_dict(),
            "outputs": {k: v for k, v in self.op.outputs.items() if not k.startswith("P_")},
            "eigenvalues": [e.as_dict() for e in self.eigen.eigenvalues],
            "label_method": self.eigen.method,
            "coefficients": {k: float(v) for k, v in self.coefficients.items()},
            "criteria": {k: float(v) for k, v in self.criteria.items()},
            "mode_criteria": {
                m: {k: float(v) for k, v in c.items()} for m, c in self.mode_criteria.items()
            },
            "polynomial": self.polynomial.tolist(),
            "hurwitz_minors": self.hurwitz_minors.tolist(),
            "hurwitz": hz.as_dict(),
            "stodola": self.stodola,
            "stable": self.stable,
        })


def analyse(model: SymbolicModel, params: BrakeParams) -> StabilityReport:
    """Steady state, linearisation and the chapter-4 stability quantities.

    Raises
    ------
    SteadyStateError
        If no (unique) steady state is found.
    """
    op = find_steady_state(model, params)
    A, B, _, _ = linear_matrices(model, op)
    eig = label_eigenvalues(A, model)
    poly = characteristic_polynomial(A)
    try:
        coeffs = {k: float(v) for k, v in thesis_coefficients(A, B, model).items()}
        crit = {k: float(v) for k, v in thesis_criteria(coeffs).items()}
        modes = {
            k: {"monotone": float(monotone_criterion(c)),
                "oscillatory": float(oscillatory_criterion(c))}
            for k, c in block_coefficients(A, B, model).items()
        }
    except ModelError:
        coeffs, crit, modes = {}, {}, {}
    hz = hurwitz_minors_exact(roots=eig.values)
    return StabilityReport(
        model.name, op, A, B, eig, poly, hz.values, stodola(poly), coeffs, crit, modes, hz,
    )
