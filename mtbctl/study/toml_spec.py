"""Reading declarative TOML files (study and envelope specs) with errors that name the
file, the line, the dotted key and the allowed choices.

Both spec formats (:mod:`mtbctl.study.spec`, :mod:`mtbctl.envelope.spec`) read their file,
parse it and walk its tables through these helpers, so a bad file gets the same kind of
message whichever command reads it.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from mtbctl.study.errors import StudyError
from mtbctl.study.toml_lines import key_lines, line_of

__all__ = ["SpecContext", "check_keys", "parse_toml", "read_spec_file", "table_of",
           "value_of"]


class SpecContext:
    """Source text, path and the key -> line map of one spec, for errors.

    Parameters
    ----------
    source : str
        The TOML text.
    path : str, optional
        The file it came from (named in errors).
    """

    def __init__(self, source: str, path: str | None) -> None:
        self.source = source
        self.path = path
        self.lines = key_lines(source)

    def error(self, message: str, *key: str, choices=None) -> StudyError:
        """A :class:`StudyError` at the dotted ``key`` (its line looked up)."""
        return StudyError(message, key=".".join(key) or None,
                          line=line_of(self.lines, tuple(key)), path=self.path,
                          choices=choices)


def read_spec_file(path: str | Path, kind: str) -> str:
    """The text of the ``kind`` file (``study``, ``envelope``) at ``path``.

    Raises
    ------
    StudyError
        If the file is missing, a folder, unreadable or not text.
    """
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyError(f"{kind} file does not exist", path=p) from None
    except IsADirectoryError:
        raise StudyError(f"is a folder; expected a {kind} file (TOML)", path=p) from None
    except OSError as exc:
        raise StudyError(f"cannot be read ({exc.strerror})", path=p) from None
    except UnicodeDecodeError:
        raise StudyError(f"is not a text (TOML) file; expected a {kind} file",
                         path=p) from None


def parse_toml(source: str, path: str | None = None) -> dict[str, Any]:
    """``tomllib.loads`` whose syntax errors become a :class:`StudyError` with the line."""
    try:
        return tomllib.loads(source)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        raise StudyError(f"not valid TOML: {exc}", line=int(m.group(1)) if m else None,
                         path=path) from None


def table_of(ctx: SpecContext, data: Mapping, key: str, *parent: str) -> dict:
    """The table ``key`` of ``data`` (empty if absent); an error if it is not a table."""
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        raise ctx.error(f"must be a table, got {type(value).__name__}", *parent, key)
    return dict(value)


def check_keys(ctx: SpecContext, table: Mapping, allowed: Sequence[str],
               where: tuple) -> None:
    """Refuse keys of ``table`` that are not ``allowed`` (naming them and the choices)."""
    for k in table:
        if k not in allowed:
            raise ctx.error(f"unknown key {k!r}", *where, k, choices=allowed)


def value_of(ctx: SpecContext, table: Mapping, key: str, typ: type, default: Any,
             *where: str) -> Any:
    """``table[key]`` checked to be of type ``typ`` (int or str); ``default`` if absent,
    and required when ``default`` is None."""
    if key not in table:
        if default is None:
            raise ctx.error("is required", *where, key)
        return default
    value = table[key]
    if typ is int and (isinstance(value, bool) or not isinstance(value, int)):
        raise ctx.error(f"must be an integer, got {value!r}", *where, key)
    if typ is str and not isinstance(value, str):
        raise ctx.error(f"must be a string, got {value!r}", *where, key)
    return value
