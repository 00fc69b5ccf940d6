"""Atomic file output: write to a temporary file beside the target, then rename.

A crash or Ctrl-C never leaves a partial or corrupted file under the final name.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from plant.atomic_io import atomic_target, atomic_write_json, atomic_write_text, to_jsonable

__all__ = ["atomic_path", "atomic_savefig", "atomic_write_json", "atomic_write_text",
           "to_jsonable"]


def atomic_path(target: str | Path, overwrite: bool = True):
    """Context manager yielding a temporary path that is renamed onto ``target``.

    See :func:`plant.atomic_io.atomic_target`.
    """
    return atomic_target(target, overwrite)


def atomic_savefig(fig, target: str | Path, save: Callable | None = None, **kwargs) -> Path:
    """Save a matplotlib figure atomically (format from the target's suffix)."""
    target = Path(target)
    with atomic_path(target) as tmp:
        fig.savefig(tmp, format=target.suffix.lstrip(".") or "png", **kwargs)
    return target
