"""Typed errors of the plant package.

Each error says what was expected and what was got, so that a user who passed a bad
value on the command line knows which field to change and to what.
"""

from __future__ import annotations

__all__ = ["ModelError", "ParameterError", "SteadyStateError"]


class ParameterError(ValueError):
    """A parameter has a bad name or a value outside its allowed range."""


class ModelError(ValueError):
    """A model, option or netlist was requested that does not exist or does not fit."""


class SteadyStateError(RuntimeError):
    """No steady state was found, or the one found is not unique nearby."""
