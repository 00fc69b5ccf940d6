"""Typed errors of the environments."""

from __future__ import annotations

from plant.errors import MtbError

__all__ = ["ActionError"]


class ActionError(MtbError, ValueError):
    """An action has the wrong shape or a non-finite value."""
