"""Linearisation at an operating point into a named ``control.StateSpace``.

The matrices are the exact AD Jacobians of the one symbolic model (README); the
thesis' printed matrices (4.3)-(4.9), (4.35), (4.38) are test oracles, not code paths.
"""

from __future__ import annotations

from typing import NamedTuple

import control
import numpy as np

from plant.operating_point import OperatingPoint, find_steady_state
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel

__all__ = ["LinearMatrices", "linear_matrices", "linearize", "linearize_at"]


class LinearMatrices(NamedTuple):
    """State-space matrices of a linearisation (SI units)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def linear_matrices(model: SymbolicModel, op: OperatingPoint) -> LinearMatrices:
    """Exact Jacobians (A, B, C, D) of ``model`` at ``op``."""
    A, B, C, D = (np.asarray(m, dtype=float) for m in model.jacobians(op.x, op.u, op.p))
    return LinearMatrices(A, B, C, D)


def linearize(
    model: SymbolicModel, op: OperatingPoint, outputs: list[str] | None = None
) -> control.StateSpace:
    """Linearise ``model`` at ``op`` into a ``control.StateSpace`` with names.

    Parameters
    ----------
    model : SymbolicModel
        The model.
    op : OperatingPoint
        Steady state to linearise at.
    outputs : list of str, optional
        Outputs to keep (default: all non-power outputs).

    Returns
    -------
    control.StateSpace
        Deviations from ``op``: states, inputs and outputs carry the model's names.
    """
    A, B, C, D = linear_matrices(model, op)
    names = list(model.output_names)
    if outputs is None:
        outputs = [n for n in names if not n.startswith("P_")]
    idx = model.output_index(outputs)
    return control.ss(
        A, B, C[idx, :], D[idx, :],
        states=list(model.state_names), inputs=list(model.input_names),
        outputs=list(outputs), name=model.name,
    )


def linearize_at(model: SymbolicModel, params: BrakeParams) -> tuple[OperatingPoint,
                                                                       control.StateSpace]:
    """Find the steady state for ``params`` and linearise there."""
    op = find_steady_state(model, params)
    return op, linearize(model, op)
