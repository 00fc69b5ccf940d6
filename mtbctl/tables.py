"""Terminal tables that fit 80 columns: one helper for every command.

A table is a list of :class:`Col` (a short name, a unit and how to format a value) and
rows of dicts. :func:`print_table` formats numbers to 4 significant digits (never cut
off: a numeric column is at least as wide as its longest value), folds long text instead
of truncating it, and when the table would still be wider than the terminal prints it
transposed (one line per column, one column per row). ``wide=True`` (the commands'
``--wide`` flag) prints the plain layout at its natural width instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, cast

from rich.console import Console
from rich.table import Table

__all__ = ["Col", "fmt_num", "print_table", "render_table", "render_tables"]

#: Width the tables must fit when the terminal does not say (and at most).
DEFAULT_WIDTH = 80


def fmt_num(x: Any, sig: int = 4) -> str:
    """``x`` with ``sig`` significant digits, no exponent between 1e-3 and 1e6.

    Integers print in full, ``None``/NaN as ``-``, booleans as ``yes``/``no``; large
    numbers are rounded to integers rather than cut (12 910.4 -> ``12910``).
    """
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    try:
        v = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(v):
        return "-"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if v == 0:
        return "0"
    mag = math.floor(math.log10(abs(v)))
    if mag >= 6 or mag < -3:
        return f"{v:.{sig - 1}e}"
    if mag >= sig - 1:
        return f"{v:.0f}"
    return f"{v:.{sig - 1 - mag}f}"


@dataclass(frozen=True)
class Col:
    """One column: dict ``key``, short ``name``, ``unit`` and an optional formatter."""

    key: str
    name: str
    unit: str = ""
    fmt: Callable[[Any], str] | None = None
    numeric: bool = True

    @property
    def header(self) -> str:
        """``name (unit)``, or the name alone without a unit."""
        return f"{self.name} ({self.unit})" if self.unit else self.name

    def cell(self, row: Mapping[str, Any]) -> str:
        """The formatted value of this column in ``row``."""
        v = row.get(self.key)
        if self.fmt is not None:
            return self.fmt(v)
        return fmt_num(v) if self.numeric and not isinstance(v, str) else str(v)


def _longest_word(text: str) -> int:
    return max((len(w) for w in text.split()), default=0)


def _fit_widths(floors: list[int], fulls: list[int], width: int) -> list[int]:
    """Column widths: at least ``floors``, grown towards ``fulls`` while the table
    (cells + 3 per column + 1) stays within ``width``."""
    widths = list(floors)
    spare = width - (sum(widths) + 3 * len(widths) + 1)
    for j, full in enumerate(fulls):
        if spare <= 0:
            break
        add = min(max(full - widths[j], 0), spare)
        widths[j] += add
        spare -= add
    return widths


def _plain(title: str | None, cols: Sequence[Col], cells: list[list[str]],
           width: int | None) -> Table:
    floors, fulls = [], []
    for j, c in enumerate(cols):
        longest = max((len(r[j]) for r in cells), default=0)
        floor = max(longest, _longest_word(c.header))
        if not c.numeric and width is not None:
            floor = min(floor, max(_longest_word(c.header), 24))
        floors.append(floor)
        fulls.append(max(longest, len(c.header)))
    widths = fulls if width is None else _fit_widths(floors, fulls, width)
    t = Table(title=title, title_justify="left")
    for c, w in zip(cols, widths, strict=True):
        t.add_column(c.header, justify="right" if c.numeric else "left", width=w,
                     overflow="fold")
    for r in cells:
        t.add_row(*r)
    return t


def _natural_width(cols: Sequence[Col], cells: list[list[str]]) -> int:
    width = 1
    for j, c in enumerate(cols):
        floor = max([len(r[j]) for r in cells] + [_longest_word(c.header)])
        if not c.numeric:
            floor = min(floor, max(_longest_word(c.header), 24))
        width += floor + 3
    return width


def render_table(cols: Sequence[Col], rows: Sequence[Mapping[str, Any]], *,
                 title: str | None = None, width: int = DEFAULT_WIDTH, wide: bool = False,
                 row_header: Col | None = None) -> Table:
    """The rich table of ``rows`` (see module docstring; the first of
    :func:`render_tables`).

    Parameters
    ----------
    cols : sequence of Col
        Columns in order.
    rows : sequence of mapping
        One dict per row.
    title : str, optional
        Table title.
    width : int
        Width to fit (characters).
    wide : bool
        Keep the plain layout at its natural width.
    row_header : Col, optional
        In the transposed layout, the column whose values head the columns (default: the
        non-numeric columns joined).
    """
    return render_tables(cols, rows, title=title, width=width, wide=wide,
                         row_header=row_header)[0]


def render_tables(cols: Sequence[Col], rows: Sequence[Mapping[str, Any]], *,
                  title: str | None = None, width: int = DEFAULT_WIDTH, wide: bool = False,
                  row_header: Col | None = None) -> list[Table]:
    """Like :func:`render_table`; a transposed table too wide for ``width`` is split into
    several tables of consecutive rows, so no number is ever folded or cut."""
    cells = [[c.cell(r) for c in cols] for r in rows]
    if wide:
        return [_plain(title, cols, cells, None)]
    if _natural_width(cols, cells) <= width or not rows:
        return [_plain(title, cols, cells, width)]
    keys = [c for c in cols if not c.numeric] if row_header is None else [row_header]
    values = [c for c in cols if c not in keys]
    heads = [" / ".join(k.cell(r) for k in keys) or str(i + 1) for i, r in enumerate(rows)]
    first = min(max([len(c.header) for c in values] + [1]), 24)
    floors = [max([len(c.cell(r)) for c in values] + [_longest_word(h), 6])
              for h, r in zip(heads, rows, strict=True)]
    chunks: list[list[int]] = [[]]
    used = first + 4
    for i, w in enumerate(floors):
        if chunks[-1] and used + w + 3 > width:
            chunks.append([])
            used = first + 4
        chunks[-1].append(i)
        used += w + 3
    tables = []
    for n, idx in enumerate(chunks):
        widths = _fit_widths([first] + [floors[i] for i in idx],
                             [first] + [max(floors[i], len(heads[i])) for i in idx], width)
        t = Table(title=title if n == 0 else None, title_justify="left")
        t.add_column(" / ".join(k.header for k in keys), width=widths[0], overflow="fold")
        for i, w in zip(idx, widths[1:], strict=True):
            t.add_column(heads[i], justify="right", width=w, overflow="fold")
        for c in values:
            t.add_row(c.header, *[c.cell(rows[i]) for i in idx])
        tables.append(t)
    return tables


def print_table(console: Console, cols: Sequence[Col], rows: Sequence[Mapping[str, Any]],
                *, title: str | None = None, wide: bool = False,
                row_header: Col | None = None) -> None:
    """Print :func:`render_table` to ``console``, fitted to min(terminal, 80) columns."""
    width = min(console.width or DEFAULT_WIDTH, DEFAULT_WIDTH)
    for t in render_tables(cols, rows, title=title, width=width, wide=wide,
                           row_header=row_header):
        if wide:
            natural = console.measure(t, options=console.options.update(width=10_000))
            out = Console(file=console.file, width=max(natural.maximum, width),
                          # rich types the property as str, the argument as a Literal
                          color_system=cast(Any, console.color_system),
                          force_terminal=console.is_terminal)
            out.print(t)
        else:
            console.print(t, width=width)
