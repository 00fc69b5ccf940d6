"""km/h and m/s meet in one place (plant/units.py); one definition per derived quantity."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest

from plant.units import KMH, kmh_to_ms, ms_to_kmh

ROOT = Path(__file__).resolve().parents[1]
CODE = ("plant", "envs", "controllers", "mtbctl", "experiments")


def _sources():
    for top in CODE:
        yield from sorted((ROOT / top).rglob("*.py"))


def test_conversions_round_trip_and_match_the_definition():
    v = np.array([0.0, 1.0, 43.2, 120.0])
    np.testing.assert_allclose(ms_to_kmh(kmh_to_ms(v)), v, rtol=1e-15)
    assert kmh_to_ms(36.0) == pytest.approx(10.0, rel=1e-15)
    assert KMH == pytest.approx(1000.0 / 3600.0, rel=1e-15)


def test_no_raw_speed_conversion_outside_units():
    """`* 3.6`, `3.6 *` and `/ 3.6` only in plant/units.py (figure sizes excepted)."""
    raw = re.compile(r"[*/]\s*3\.6\b(?!\s*\))|\b3\.6\s*\*")
    bad = []
    for f in _sources():
        if f == ROOT / "plant" / "units.py":
            continue
        for k, line in enumerate(f.read_text("utf-8").splitlines(), 1):
            code = line.split("#", 1)[0]
            if raw.search(code) and "figsize" not in code:
                bad.append(f"{f.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not bad, "\n".join(bad)


def test_one_definition_each():
    names = ("critical_speed", "kmh_to_ms", "ms_to_kmh")
    defs: dict[str, list[str]] = {n: [] for n in names}
    for f in _sources():
        for node in ast.walk(ast.parse(f.read_text("utf-8"))):
            if isinstance(node, ast.FunctionDef) and node.name in defs:
                defs[node.name].append(f"{f.relative_to(ROOT)}:{node.lineno}")
    assert all(len(v) == 1 for v in defs.values()), defs
