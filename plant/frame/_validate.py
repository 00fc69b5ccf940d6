"""Shared input validation for the frame sub-package.

Raises :class:`plant.errors.ParameterError` (a ``ValueError``), the typed error of every
parameter check in the plant, naming the field, the value and the allowed range.
"""

from __future__ import annotations

import math

from plant.errors import ParameterError

__all__ = ["check_range"]


def check_range(
    owner: str,
    field: str,
    value: float,
    lo: float = 0.0,
    hi: float = math.inf,
    *,
    lo_open: bool = True,
) -> None:
    """Raise :class:`ParameterError` unless ``value`` is finite and inside the allowed range.

    Parameters
    ----------
    owner : str
        Name of the object holding the field (used in the message).
    field : str
        Field name.
    value : float
        Value to check.
    lo, hi : float
        Lower and upper bounds.
    lo_open : bool
        If True the lower bound is exclusive (``value > lo``), else inclusive.
    """
    ok_lo = value > lo if lo_open else value >= lo
    if not (isinstance(value, int | float) and math.isfinite(value) and ok_lo and value <= hi):
        bracket = "(" if lo_open else "["
        raise ParameterError(
            f"{owner}.{field} = {value!r} is outside the allowed range {bracket}{lo}, {hi}]"
        )
