"""Line numbers of keys in TOML source text.

``tomllib`` parses but does not report where a key was written, so validation errors
could not point at a line. :func:`key_lines` scans the source once and maps every dotted
key path (table headers, dotted keys and the keys of one-line inline tables) to the
first line that defines it; :func:`line_of` looks up a path, falling back to the
nearest enclosing table.
"""

from __future__ import annotations

import re

__all__ = ["key_lines", "line_of"]

_HEADER = re.compile(r"^\s*\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_PART = r"""(?:"[^"]*"|'[^']*'|[A-Za-z0-9_\-]+)"""
_KEY = re.compile(rf"^\s*({_PART}(?:\s*\.\s*{_PART})*)\s*=")
_INLINE_KEY = re.compile(r"""(?:[{,]\s*)("[^"]*"|'[^']*'|[A-Za-z0-9_\-]+)\s*=""")


def _split_key(text: str) -> tuple[str, ...]:
    parts = re.findall(r""""[^"]*"|'[^']*'|[A-Za-z0-9_\-]+""", text)
    return tuple(p.strip("\"'") for p in parts)


def key_lines(source: str) -> dict[tuple[str, ...], int]:
    """Map each key path to the 1-based line where it first appears.

    Parameters
    ----------
    source : str
        TOML text.

    Returns
    -------
    dict
        ``("grid", "C_rot", "n") -> 12``; table headers and every prefix of a dotted key
        are included.
    """
    lines: dict[tuple[str, ...], int] = {}
    table: tuple[str, ...] = ()
    in_multiline = False
    for number, raw in enumerate(source.splitlines(), start=1):
        if raw.count('"""') % 2 == 1 or raw.count("'''") % 2 == 1:
            in_multiline = not in_multiline
            if not in_multiline:
                continue
        elif in_multiline:
            continue
        header = _HEADER.match(raw)
        if header:
            table = _split_key(header.group(1))
            for k in range(1, len(table) + 1):
                lines.setdefault(table[:k], number)
            continue
        key = _KEY.match(raw)
        if not key:
            continue
        path = table + _split_key(key.group(1))
        for k in range(1, len(path) + 1):
            lines.setdefault(path[:k], number)
        rest = raw[key.end():]
        if "{" in rest:
            for inner in _INLINE_KEY.finditer(rest):
                lines.setdefault((*path, inner.group(1).strip("\"'")), number)
    return lines


def line_of(lines: dict[tuple[str, ...], int], path: tuple[str, ...]) -> int | None:
    """Line of ``path`` or of its longest defined prefix (None if none is defined)."""
    for k in range(len(path), 0, -1):
        if path[:k] in lines:
            return lines[path[:k]]
    return None
