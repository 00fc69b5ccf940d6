"""Checks of numeric inputs, shared by the library, the study files and the command line.

Each check returns the value (converted) or raises :class:`~plant.errors.ParameterError`
whose message names the field or option, the value in the caller's units and the allowed
range, e.g. ``--speed-kmh = -5 km/h must be >= 0 km/h``. The command line wraps these in
option callbacks (:mod:`mtbctl.validate`); new commands should use them too, so that every
option gets the same rule and the same wording.

Sizes: :func:`check_memory` refuses a grid or an output whose arrays would need more than
:data:`MEMORY_LIMIT_BYTES` (the smaller of 4 GiB and half the machine's memory) and says
how much it would need.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

from plant.errors import ParameterError

__all__ = [
    "MEMORY_LIMIT_BYTES",
    "check_count",
    "check_finite",
    "check_interval",
    "check_memory",
    "check_nonempty",
    "check_positive",
    "format_bytes",
]


def _physical_memory() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return float(8 << 30)


MEMORY_LIMIT_BYTES: float = min(float(4 << 30), 0.5 * _physical_memory())
"""Largest array memory (bytes) one command may allocate for a grid or an output."""


def _show(value: Any, unit: str) -> str:
    text = f"{value:g}" if isinstance(value, float) else str(value)
    return f"{text} {unit}".rstrip()


def _number(name: str, value: Any, unit: str) -> float:
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, got {value!r}") from None
    return x


def check_finite(name: str, value: Any, unit: str = "", lo: float | None = None,
                 hi: float | None = None, lo_open: bool = False,
                 hi_open: bool = False) -> float:
    """Return ``value`` as a finite float within [lo, hi] (open ends if asked).

    Parameters
    ----------
    name : str
        Field or option name used in the message (``--t-end``).
    value : number
        The value, in the user's units.
    unit : str
        Unit shown after the value and the bounds (``s``, ``km/h``).
    lo, hi : float, optional
        Bounds in the same units.
    lo_open, hi_open : bool
        Exclude the bound itself.
    """
    x = _number(name, value, unit)
    if not math.isfinite(x):
        raise ParameterError(f"{name} = {_show(x, unit)} must be a finite number")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        op = ">" if lo_open else ">="
        raise ParameterError(f"{name} = {_show(x, unit)} must be {op} {_show(lo, unit)}")
    if hi is not None and (x > hi or (hi_open and x == hi)):
        op = "<" if hi_open else "<="
        raise ParameterError(f"{name} = {_show(x, unit)} must be {op} {_show(hi, unit)}")
    return x


def check_positive(name: str, value: Any, unit: str = "") -> float:
    """Return ``value`` if it is finite and > 0."""
    return check_finite(name, value, unit, lo=0.0, lo_open=True)


def check_count(name: str, value: Any, lo: int = 1, hi: int | None = None) -> int:
    """Return ``value`` as an int in [lo, hi]."""
    if isinstance(value, bool) or not isinstance(value, int | float) or (
            isinstance(value, float) and not value.is_integer()):
        raise ParameterError(f"{name} must be a whole number, got {value!r}")
    n = int(value)
    if n < lo:
        raise ParameterError(f"{name} = {n} must be >= {lo}")
    if hi is not None and n > hi:
        raise ParameterError(f"{name} = {n} must be <= {hi}")
    return n


def check_interval(name: str, lo: Any, hi: Any, unit: str = "") -> tuple[float, float]:
    """Return ``(lo, hi)`` if both are finite and ``lo < hi``."""
    a, b = _number(name, lo, unit), _number(name, hi, unit)
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ParameterError(f"{name} = {_show(a, '')} {_show(b, unit)} must be two finite "
                             "numbers LO HI")
    if not a < b:
        raise ParameterError(f"{name} = {_show(a, '')} {_show(b, unit)} needs LO < HI")
    return a, b


def check_nonempty(name: str, items: Sequence[Any], what: str = "value") -> Sequence[Any]:
    """Return ``items`` if it holds at least one entry."""
    if len(items) == 0:
        raise ParameterError(f"{name} is empty; give at least one {what}")
    return items


def format_bytes(n: float) -> str:
    """``1.5 GB``-style size (decimal units)."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n:.0f} B"


def check_memory(name: str, n_values: float, bytes_per_value: float = 8.0,
                 what: str = "values") -> None:
    """Refuse an allocation of ``n_values`` numbers that would exceed the memory limit.

    Parameters
    ----------
    name : str
        The options that set the size (``--nx x --ny``), named in the message.
    n_values : float
        Number of stored numbers (may exceed the int range).
    bytes_per_value : float
        Memory per number, including work arrays of the computation.
    what : str
        What is counted (``grid points``, ``output samples``).
    """
    need = float(n_values) * float(bytes_per_value)
    if not math.isfinite(need) or need > MEMORY_LIMIT_BYTES:
        raise ParameterError(
            f"{name}: {n_values:.3g} {what} would need about {format_bytes(need)} of memory "
            f"(limit {format_bytes(MEMORY_LIMIT_BYTES)}); use fewer points")
