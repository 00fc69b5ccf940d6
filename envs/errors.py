"""Typed errors of the environments."""

from __future__ import annotations

__all__ = ["ActionError"]


class ActionError(ValueError):
    """An action has the wrong shape or a non-finite value."""
