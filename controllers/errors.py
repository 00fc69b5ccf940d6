"""Typed errors of the controller package."""

from __future__ import annotations

from plant.errors import ModelError

__all__ = ["DesignError"]


class DesignError(ModelError):
    """A controller cannot be designed as asked (unstabilisable plant or weights,
    wrong weight dimensions, a Riccati equation without a stabilising solution)."""
