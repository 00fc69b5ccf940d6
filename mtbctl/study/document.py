"""A small report document written as Markdown and as one self-contained HTML page.

:class:`ReportDocument` collects headings, paragraphs, tables and figures, then writes
``NAME.md`` (figures as PNG files in ``figures/``) and ``NAME.html`` (the same PNGs
embedded as base64, no external files) atomically. Study reports use it; ``mtbctl
reproduce`` and ``mtbctl demo`` can build their pages with the same calls.
"""

from __future__ import annotations

import base64
import html
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from mtbctl.study.plots import fig_to_png
from plant.atomic_io import (
    atomic_target,
    atomic_write_text,
    check_writable,
    record_written,
    written_files,
)

__all__ = ["ReportDocument", "format_value"]

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;
max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45}
table{border-collapse:collapse;margin:0.6em 0 1.2em;font-size:0.9em}
th,td{border:1px solid #bbb;padding:3px 8px;text-align:right}
th{background:#eee}td:first-child,th:first-child{text-align:left}
figure{margin:1em 0}figcaption{font-size:0.9em;color:#444}
code{background:#f3f3f3;padding:0 3px}img{max-width:100%}
"""


def format_value(value: Any) -> str:
    """Format a table cell: floats with 5 significant digits, None/NaN as ``-``."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "-"
        return f"{value:.5g}"
    return str(value)


@dataclass
class _Block:
    kind: str
    data: Any


@dataclass
class ReportDocument:
    """Markdown + HTML report builder.

    Parameters
    ----------
    title : str
        Page title (first heading).
    """

    title: str
    blocks: list[_Block] = field(default_factory=list)

    def heading(self, text: str, level: int = 2) -> None:
        """Add a heading (level 2 = section)."""
        self.blocks.append(_Block("heading", (level, text)))

    def paragraph(self, text: str) -> None:
        """Add a paragraph (``code`` in backticks and **bold** are rendered)."""
        self.blocks.append(_Block("paragraph", text))

    def table(self, columns: Sequence[str], rows: Sequence[Sequence[Any]],
              caption: str | None = None) -> None:
        """Add a table; cells are formatted by :func:`format_value`."""
        self.blocks.append(_Block("table", (list(columns), [list(r) for r in rows], caption)))

    def figure(self, fig: Figure | bytes, name: str, caption: str) -> None:
        """Add a figure (a matplotlib figure, rendered now, or PNG bytes)."""
        png = fig if isinstance(fig, bytes) else fig_to_png(fig)
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name)
        self.blocks.append(_Block("figure", (safe, png, caption)))

    # --- rendering ----------------------------------------------------------------------
    def markdown(self) -> str:
        """The document as Markdown (figures referenced as ``figures/NAME.png``)."""
        out = [f"# {self.title}", ""]
        for b in self.blocks:
            if b.kind == "heading":
                level, text = b.data
                out += ["#" * level + " " + text, ""]
            elif b.kind == "paragraph":
                out += [b.data, ""]
            elif b.kind == "table":
                cols, rows, caption = b.data
                if caption:
                    out += [f"*{caption}*", ""]
                out.append("| " + " | ".join(cols) + " |")
                out.append("|" + "|".join("---" for _ in cols) + "|")
                out += ["| " + " | ".join(format_value(v) for v in r) + " |" for r in rows]
                out.append("")
            elif b.kind == "figure":
                name, _, caption = b.data
                out += [f"![{caption}](figures/{name}.png)", "", f"*{caption}*", ""]
        return "\n".join(out)

    def html(self) -> str:
        """The document as one self-contained HTML page (PNGs embedded as base64)."""
        parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'>",
                 f"<title>{html.escape(self.title)}</title><style>{_CSS}</style></head><body>",
                 f"<h1>{html.escape(self.title)}</h1>"]
        for b in self.blocks:
            if b.kind == "heading":
                level, text = b.data
                parts.append(f"<h{level}>{html.escape(text)}</h{level}>")
            elif b.kind == "paragraph":
                parts.append(f"<p>{_inline(b.data)}</p>")
            elif b.kind == "table":
                cols, rows, caption = b.data
                cap = f"<caption>{_inline(caption)}</caption>" if caption else ""
                head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
                body = "".join(
                    "<tr>" + "".join(f"<td>{html.escape(format_value(v))}</td>" for v in r)
                    + "</tr>" for r in rows)
                parts.append(f"<table>{cap}<tr>{head}</tr>{body}</table>")
            elif b.kind == "figure":
                name, png, caption = b.data
                data = base64.b64encode(png).decode("ascii")
                parts.append(f"<figure id='{name}'><img alt='{html.escape(caption)}' "
                             f"src='data:image/png;base64,{data}'>"
                             f"<figcaption>{_inline(caption)}</figcaption></figure>")
        parts.append("</body></html>")
        return "\n".join(parts)

    def write(self, out_dir: str | Path, stem: str = "report") -> tuple[Path, Path]:
        """Write ``stem.md``, ``stem.html`` and ``figures/*.png`` atomically.

        PNGs in ``figures/`` that an earlier build wrote (listed in the folder's manifest,
        :func:`plant.atomic_io.record_written`) and this document does not contain are
        removed, so the Markdown never sits beside stale figures; other files are never
        touched. Files of an earlier build are replaced; any other existing file is
        replaced only if overwriting is allowed (``--force``).

        Returns
        -------
        (Path, Path)
            The Markdown and HTML files.
        """
        out_dir = Path(out_dir)
        ours = written_files(out_dir)
        figures = {f"figures/{b.data[0]}.png" for b in self.blocks if b.kind == "figure"}
        targets = [*sorted(figures), f"{stem}.md", f"{stem}.html"]
        for rel in targets:  # refuse before writing anything
            check_writable(out_dir / rel, True if rel in ours else None)
        for rel in sorted(ours):
            if rel.startswith("figures/") and rel.endswith(".png") and rel not in figures:
                (out_dir / rel).unlink(missing_ok=True)  # a figure of an earlier build
        for b in self.blocks:
            if b.kind == "figure":
                name, png, _ = b.data
                rel = f"figures/{name}.png"
                with atomic_target(out_dir / rel, True if rel in ours else None) as tmp:
                    tmp.write_bytes(png)
        md = atomic_write_text(out_dir / f"{stem}.md", self.markdown(),
                               True if f"{stem}.md" in ours else None)
        page = atomic_write_text(out_dir / f"{stem}.html", self.html(),
                                 True if f"{stem}.html" in ours else None)
        kept = {r for r in ours if not (r.startswith("figures/") and r not in figures)}
        record_written(out_dir, kept | set(targets))
        return md, page


def _inline(text: str) -> str:
    text = html.escape(text)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", text)
