"""Typed errors of the study layer.

A :class:`StudyError` names the study file, the line and the dotted key of the entry that
is wrong and, where the value has to come from a fixed set, the valid choices, so that a
user can fix the file without reading code.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from plant.errors import MtbError

__all__ = ["StudyError", "StudyMismatchError"]


class StudyError(MtbError, ValueError):
    """A study file is invalid.

    Parameters
    ----------
    message : str
        What is wrong (without location).
    key : str, optional
        Dotted key of the offending entry (``grid.C_rot.n``).
    line : int, optional
        1-based line of that key in the study file.
    path : path, optional
        The study file.
    choices : iterable of str, optional
        The valid values or keys, listed in the message.
    """

    def __init__(
        self,
        message: str,
        key: str | None = None,
        line: int | None = None,
        path: str | Path | None = None,
        choices: Iterable[str] | None = None,
    ) -> None:
        self.message = message
        self.key = key
        self.line = line
        self.path = None if path is None else str(path)
        self.choices = None if choices is None else tuple(choices)
        super().__init__(self._text())

    def _text(self) -> str:
        where = self.path or "<study>"
        if self.line is not None:
            where += f":{self.line}"
        text = f"{where}: "
        if self.key:
            text += f"key {self.key!r}: "
        text += self.message
        if self.choices:
            text += f"; valid choices: {', '.join(self.choices)}"
        return text


class StudyMismatchError(StudyError):
    """The output folder holds results of a different study (another study hash)."""
