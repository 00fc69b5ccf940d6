"""The shared table helper: 80 columns, numbers never cut, transposed when needed."""

from __future__ import annotations

import io

import numpy as np
import pytest
from rich.console import Console

from mtbctl.tables import Col, fmt_num, print_table


@pytest.mark.parametrize(("x", "text"), [
    (12910.37, "12910"), (1291.04, "1291"), (129.1037, "129.1"), (0.70049, "0.7005"),
    (-0.0123456, "-0.01235"), (1.5e-5, "1.500e-05"), (2.5e7, "2.500e+07"), (0.0, "0"),
    (None, "-"), (float("nan"), "-"), (7, "7"), (True, "yes"), ("lqr", "lqr"),
])
def test_fmt_num(x, text):
    assert fmt_num(x) == text


def _render(cols, rows, width=80, **kw) -> str:
    buf = io.StringIO()
    con = Console(file=buf, width=width, force_terminal=False, color_system=None)
    print_table(con, cols, rows, title="t", **kw)
    return buf.getvalue()


def _rows(n_rows, n_metrics, rng):
    names = ["none", "lqr-pressure-hp", "design-d2", "design-d3+lqr-voltage-hp", "lqg-both"]
    return [{"scenario": "frame-brake-ez045", "controller": names[i % len(names)],
             **{f"m{j}": float(rng.lognormal(3, 4)) * rng.choice([-1, 1])
                for j in range(n_metrics)}} for i in range(n_rows)]


@pytest.mark.parametrize(("n_rows", "n_metrics"), [(1, 3), (3, 10), (7, 12), (12, 2)])
def test_every_line_fits_and_every_number_is_whole(n_rows, n_metrics):
    rng = np.random.default_rng(n_rows * 100 + n_metrics)
    cols = [Col("scenario", "scenario", numeric=False),
            Col("controller", "controller", numeric=False),
            *[Col(f"m{j}", f"metric {j}", "N") for j in range(n_metrics)]]
    rows = _rows(n_rows, n_metrics, rng)
    out = _render(cols, rows)
    assert max(len(line) for line in out.splitlines()) <= 80
    assert "…" not in out
    tokens = set(out.replace("│", " ").split())
    for r in rows:
        for j in range(n_metrics):
            assert fmt_num(r[f"m{j}"]) in tokens


def test_wide_keeps_the_plain_layout():
    rng = np.random.default_rng(1)
    cols = [Col("controller", "controller", numeric=False),
            *[Col(f"m{j}", f"metric number {j}", "N") for j in range(12)]]
    rows = _rows(2, 12, rng)
    out = _render(cols, rows, wide=True)
    header = next(line for line in out.splitlines() if "controller" in line)
    assert "metric number 11 (N)" in header  # one line per row, natural width
    assert max(len(line) for line in out.splitlines()) > 80
