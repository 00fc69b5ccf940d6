"""The parameter table is written once: the ``BrakeParams`` docstring states the units of
:data:`plant.params.FIELD_SPECS` and the Table 4.1 values of the field defaults."""

from __future__ import annotations

import dataclasses
import re

import pytest

from plant.params import FIELD_SPECS, BrakeParams, field_names

_NUM = r"[-+]?\d+(?:[ _]\d{3})*(?:\.\d+)?(?:e[-+]?\d+)?"


def _attributes() -> dict[tuple[str, ...], str]:
    doc = BrakeParams.__doc__ or ""
    section = doc.split("Attributes\n    ----------\n", 1)[1]
    entries: dict[tuple[str, ...], str] = {}
    names: tuple[str, ...] | None = None
    for line in section.splitlines():
        m = re.match(r"^    (\w[\w, \n]*?) : ", line)
        if m:
            names = tuple(n.strip() for n in m.group(1).split(","))
            entries[names] = ""
        elif names is not None and line.strip() and not re.match(r"^    \w", line):
            entries[names] += " " + line.strip()
        elif names is not None and re.match(r"^    \w[\w, ]*,$", line):  # names over 2 lines
            more = tuple(n.strip() for n in line.strip().rstrip(",").split(","))
            text = entries.pop(names)
            names = more + names
            entries[names] = text
    return entries


def _number(text: str) -> float:
    return float(text.replace(" ", "").replace("_", ""))


def _default(name: str):
    return {f.name: f.default for f in dataclasses.fields(BrakeParams)}[name]


def test_every_field_is_documented_once():
    documented = [n for names in _attributes() for n in names]
    assert sorted(documented) == sorted(field_names())


@pytest.mark.parametrize("name", [n for n in FIELD_SPECS if n in field_names()])
def test_docstring_unit_is_the_field_spec_unit(name):
    """A single-field entry names the unit of FIELD_SPECS in parentheses."""
    entry = next((t, names) for names, t in _attributes().items() if name in names)
    text, names = entry
    unit = FIELD_SPECS[name].unit
    if len(names) > 1:  # grouped entry (c_x, d_x; a_hyp, b_hyp, a_hyp0): the unit is named
        assert re.search(rf"\({re.escape(unit)}[),]", text), (name, unit, text)
    else:
        assert f"({unit})" in text, (name, unit, text)


def test_table_4_1_values_in_the_docstring_are_the_defaults():
    checked = 0
    for names, text in _attributes().items():
        m = re.search(rf"Table 4\.1: ({_NUM})", text)
        if m and len(names) == 1:
            assert _number(m.group(1)) == pytest.approx(_default(names[0])), names
            checked += 1
        lst = re.search(rf"\(m\): ({_NUM}(?:, {_NUM})+)\.", text)
        if lst and len(names) > 1:
            values = [_number(v) for v in lst.group(1).split(", ")]
            assert values == pytest.approx([_default(n) for n in names]), names
            checked += len(names)
    assert checked >= 15  # C_rot, c_rot0, D, a, l, k_mu, G, R_el, N, R_m0, A, mu0, ...
