"""Stability quantities over a parameter grid, vectorised (shared by borders, maps, loci).

:func:`evaluate_grid` runs :func:`plant.batch.batch_linearize` over a
:class:`~plant.grid.ParamGrid` and computes, per point, the labelled eigenvalues, the
thesis coefficients and criteria, and any named criterion of :data:`CRITERIA`:

- ``oscillatory``: (4.17) single / (4.40) series / (4.42) parallel; > 0 is stable,
- ``monotone``: (4.16) / (4.39) / (4.41); > 0 is stable,
- ``a22``: the damping term (4.5); > 0 is positive damping,
- ``mode:<name>``: -max Re λ of the oscillatory eigenvalues of that pattern (so > 0 is
  stable, like the others); robust where two pairs coincide (a Hurwitz minor only
  touches zero there),
- ``max-re``: -max Re λ over all eigenvalues.

Every criterion is signed so that a positive value means "stable in this respect".
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plant.batch import BatchResult, batch_linearize
from plant.criteria import (
    block_coefficients,
    monotone_criterion,
    oscillatory_criterion,
    thesis_coefficients,
    thesis_criteria,
)
from plant.eigen import BatchLabels, label_eigenvalues_batch, sign_patterns
from plant.errors import ModelError, unknown_choice
from plant.grid import ParamGrid
from plant.model_info import LeverInfo
from plant.progress import ProgressFn
from plant.symbolic import SymbolicModel

__all__ = [
    "COEFFICIENT_CRITERIA",
    "CRITERIA",
    "GridEvaluation",
    "check_criterion",
    "evaluate_grid",
    "resolve_mode",
]

CRITERIA = ("oscillatory", "monotone", "a22", "max-re")
"""Criteria names besides ``mode:<pattern>``."""

COEFFICIENT_CRITERIA = ("oscillatory", "monotone", "a22")
"""The criteria built from the thesis coefficients, which only the lever models have."""


def resolve_mode(model: SymbolicModel, mode: str) -> str:
    """Pattern name of ``mode`` for ``model``.

    A one-magnet model has the single pattern ``oscillatory``; ``symmetric`` is accepted
    for it too (the single magnet is the symmetric quarter of the double models).
    """
    pats = sign_patterns(model)
    if len(pats) == 1 and mode == "symmetric":
        return next(iter(pats))
    return mode


def check_criterion(model: SymbolicModel, criterion: str) -> None:
    """Raise ModelError unless ``criterion`` applies to ``model``."""
    if criterion.startswith("mode:"):
        mode = resolve_mode(model, criterion[5:])
        pats = sign_patterns(model)
        if mode not in pats:
            raise ModelError(
                f"criterion {criterion!r}: model {model.name!r} has the modes "
                f"{', '.join(pats)}; use mode:<one of them>"
            )
        return
    if criterion not in CRITERIA:
        modes = ", ".join(f"mode:{m}" for m in sign_patterns(model))
        raise unknown_choice("criterion", criterion, CRITERIA, extra=f", {modes}")
    if criterion in COEFFICIENT_CRITERIA and not isinstance(model.info, LeverInfo):
        modes = ", ".join(f"mode:{m}" for m in sign_patterns(model))
        raise ModelError(
            f"criterion {criterion!r} is built from the thesis coefficients (4.3)-(4.9) of "
            f"the lever models; model {model.name!r} has the eigenvalue criteria max-re, "
            f"{modes}")


@dataclass
class GridEvaluation:
    """Stability quantities at every point of a grid.

    Attributes
    ----------
    model : SymbolicModel
    grid : ParamGrid
    batch : BatchResult
        Steady states and matrices.
    labels : BatchLabels
        Labelled eigenvalues.
    coefficients : dict of str to numpy.ndarray
        Thesis coefficients per point (see :func:`plant.criteria.thesis_coefficients`).
    criteria : dict of str to numpy.ndarray
        ``monotone`` and ``oscillatory`` (thesis forms) per point.
    mode_criteria : dict
        Pattern -> {monotone, oscillatory} of each pattern block (valid for any c_x).
    """

    model: SymbolicModel
    grid: ParamGrid
    batch: BatchResult
    labels: BatchLabels
    coefficients: dict = field(default_factory=dict)
    criteria: dict = field(default_factory=dict)
    mode_criteria: dict = field(default_factory=dict)

    def value(self, criterion: str) -> np.ndarray:
        """Values of ``criterion`` (positive = stable in that respect) per point."""
        check_criterion(self.model, criterion)
        if criterion.startswith("mode:"):
            return -self.labels.max_real(resolve_mode(self.model, criterion[5:]))
        if criterion == "max-re":
            return -self.labels.max_real()
        if criterion == "a22":
            return self.coefficients["a22"]
        return self.criteria[criterion]

    def reshaped(self, values: np.ndarray) -> np.ndarray:
        """``values`` in the grid's shape."""
        return np.asarray(values).reshape(self.grid.shape)

    @property
    def stable(self) -> np.ndarray:
        """All eigenvalues in the open left half-plane."""
        return self.labels.max_real() < 0


def evaluate_grid(
    model: SymbolicModel,
    grid: ParamGrid,
    progress: ProgressFn | None = None,
    chunk: int = 20_000,
) -> GridEvaluation:
    """Steady states, labelled eigenvalues, coefficients and criteria over ``grid``.

    Raises
    ------
    ModelError
        If an axis varies a parameter the model was built without (``kappa`` on a model
        without lateral friction: set ``kappa > 0`` in the base parameters).
    """
    opts = model.info.options if isinstance(model.info, LeverInfo) else None
    if "kappa" in grid.axes and opts is not None and not opts.lateral_friction:
        raise ModelError(
            f"model {model.name!r} was built without lateral friction, so the axis 'kappa' "
            "would have no effect; set kappa > 0 in the base parameters (--set kappa=0.2)"
        )
    batch = batch_linearize(model, grid.P, grid=grid, progress=progress, chunk=chunk)
    A, B = batch.matrices()
    labels = label_eigenvalues_batch(A, model)
    ev = GridEvaluation(model, grid, batch, labels)
    try:
        blocks = block_coefficients(A, B, model)
        ev.coefficients = thesis_coefficients(A, B, model, blocks)
        ev.criteria = thesis_criteria(ev.coefficients)
        ev.mode_criteria = {
            k: {"monotone": monotone_criterion(c), "oscillatory": oscillatory_criterion(c)}
            for k, c in blocks.items()
        }
    except ModelError:
        pass  # not a lever model: eigenvalue criteria only
    return ev
