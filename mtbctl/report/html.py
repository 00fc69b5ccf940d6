"""One self-contained HTML page from a report written as Markdown (``mtbctl demo``).

:func:`markdown_to_html` renders the report's Markdown (CommonMark + tables, via
markdown-it-py) and embeds every local PNG it references as a base64 ``data:`` URI, so
the page is one file that can be mailed or archived without its figure folder. Wide
tables scroll inside their own box and figures shrink to the page width, so nothing runs
past the right edge of the window (checked in a real headless browser by the tests).
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

from plant.atomic_io import atomic_write_text

__all__ = ["CSS", "markdown_to_html", "write_html_report"]

CSS = """
*{box-sizing:border-box}
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;
max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.45;
overflow-wrap:anywhere}
h1,h2,h3{line-height:1.2}
.table-wrap{max-width:100%;overflow-x:auto;margin:0.6em 0 1.2em}
table{border-collapse:collapse;font-size:0.88em}
th,td{border:1px solid #bbb;padding:3px 8px;vertical-align:top;overflow-wrap:normal}
th{background:#eee}
img{max-width:100%;height:auto;display:block;margin:0.8em 0}
code{background:#f3f3f3;padding:0 3px;overflow-wrap:anywhere}
pre{max-width:100%;overflow-x:auto;background:#f6f6f6;padding:0.6em}
sub{color:#666}
"""
"""Style of the page (no external fonts or files)."""

_IMG = re.compile(r'<img src="([^"]+)"')


def _embed_images(body: str, base: Path) -> str:
    def repl(m: re.Match) -> str:
        src = html.unescape(m.group(1))
        if src.startswith(("data:", "http://", "https://")):
            return m.group(0)
        path = (base / src).resolve()
        if path.suffix.lower() != ".png" or not path.is_file():
            raise FileNotFoundError(f"report figure {src!r} not found in {base}")
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        return f'<img src="data:image/png;base64,{data}"'

    return _IMG.sub(repl, body)


def markdown_to_html(markdown: str, base: str | Path, title: str = "mtbctl report") -> str:
    """The HTML page of ``markdown`` with the PNGs under ``base`` embedded.

    Raises
    ------
    FileNotFoundError
        If a referenced local figure does not exist (a page with a broken figure is
        not written).
    """
    from markdown_it import MarkdownIt

    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    body = md.render(markdown)
    body = body.replace("<table>", '<div class="table-wrap"><table>').replace(
        "</table>", "</table></div>")
    body = _embed_images(body, Path(base))
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{html.escape(title)}</title><style>{CSS}</style></head>"
            f"<body>\n{body}</body></html>\n")


def write_html_report(markdown_path: str | Path, html_path: str | Path | None = None,
                      title: str | None = None) -> Path:
    """Write the self-contained HTML of a Markdown report beside it (atomically)."""
    src = Path(markdown_path)
    text = src.read_text("utf-8")
    if title is None:
        first = next((ln for ln in text.splitlines() if ln.startswith("# ")), "# mtbctl")
        title = first[2:].strip()
    out = Path(html_path) if html_path is not None else src.with_suffix(".html")
    return atomic_write_text(out, markdown_to_html(text, src.parent, title))
