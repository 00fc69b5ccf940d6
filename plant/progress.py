"""The progress-callback protocol of the library layers.

Long computations (simulations, design grids, evaluation runs, report sections) take an
optional ``progress`` callback and call it as ``progress(done, total, label)``: ``done``
units of ``total`` are finished (floats, so a run can report a fraction of itself),
``label`` names what is being worked on. The library never draws anything; the command
line turns the calls into a rich progress bar with an ETA on stderr
(:mod:`mtbctl.progress`), and a script can pass any callable (a logger, a GUI).

``None`` means no reporting; :func:`report` and :func:`scaled` make the ``None`` case
free for the caller.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Protocol, TypeVar

__all__ = ["ProgressFn", "report", "scaled", "tracked"]

T = TypeVar("T")


class ProgressFn(Protocol):
    """``progress(done, total, label)``: ``done`` of ``total`` units finished."""

    def __call__(self, done: float, total: float, label: str = "") -> None: ...


def report(progress: ProgressFn | None, done: float, total: float, label: str = "") -> None:
    """Call ``progress`` if there is one."""
    if progress is not None:
        progress(float(done), float(total), label)


def scaled(progress: ProgressFn | None, offset: float, span: float, total: float,
           prefix: str = "") -> ProgressFn | None:
    """A callback for one part of a larger job.

    The part covers ``span`` of the outer ``total`` units, starting at ``offset``; its own
    ``(done, total)`` calls are mapped into that span, its labels get ``prefix``.
    """
    if progress is None:
        return None
    outer = progress
    outer_total = total

    def inner(done: float, total: float, label: str = "") -> None:
        frac = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        text = f"{prefix}: {label}" if prefix and label else (prefix or label)
        outer(offset + span * frac, outer_total, text)

    return inner


def tracked(items: Iterable[T], progress: ProgressFn | None, total: int,
            label: str = "") -> Iterator[T]:
    """Yield ``items``, reporting each finished one (``label`` may use ``{item}``)."""
    for k, item in enumerate(items):
        yield item
        report(progress, k + 1, total, label.format(item=item) if label else "")
