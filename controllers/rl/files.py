"""Atomic file output for the RL tools (controllers may not import :mod:`mtbctl`).

Re-exports the one implementation in :mod:`plant.atomic_io`.
"""

from __future__ import annotations

from plant.atomic_io import atomic_target as atomic_path
from plant.atomic_io import atomic_write_json, atomic_write_text
from plant.atomic_io import to_jsonable as jsonable

__all__ = ["atomic_path", "atomic_write_json", "atomic_write_text", "jsonable"]
