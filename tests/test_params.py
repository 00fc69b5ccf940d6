"""Parameter validation, overrides, derived values and presets."""

from __future__ import annotations

import math

import pytest

from plant.errors import ParameterError
from plant.params import BrakeParams, field_names, parse_overrides
from plant.presets import PRESETS, preset


def test_table_4_1_derived_values():
    """Table 4.1: I_MG,0 = 2.25 kg m^2 (m_MG a^2), omega_0 = sqrt(c_rot / I)."""
    p = preset("thesis-ch4")
    assert p.I_MG0 == pytest.approx(2.25)
    assert p.c_rot == pytest.approx(50_000.0)
    assert p.omega0 == pytest.approx(math.sqrt(50_000 / 2.25))
    assert p.d_rot == pytest.approx(2 * p.omega0 * 0.025)  # printed (3.2)
    assert p.c_x_eff == pytest.approx(p.c_rot / (2 * p.b**2))
    assert p.d_x_eff == pytest.approx(p.d_rot / (2 * p.b**2))


def test_derived_values_follow_overrides():
    p = BrakeParams().replace(C_rot=2.0, a=0.1)
    assert p.I_MG0 == pytest.approx(100 * 0.01)
    assert p.c_rot == pytest.approx(100_000.0)
    assert p.c_x_eff == pytest.approx(p.c_rot / (2 * p.b**2))
    tb = BrakeParams(damping_convention="textbook")
    assert tb.d_rot == pytest.approx(2 * tb.I_MG0 * tb.omega0 * tb.D)


@pytest.mark.parametrize(
    ("name", "value", "match"),
    [
        ("m_MG", -1.0, r"'m_MG' = -1.0 kg is outside its allowed range \(0, inf\)"),
        ("C_rot", 0.0, r"'C_rot' = 0.0 .* \(0, inf\)"),
        ("G", float("nan"), r"'G' = nan"),
        ("R_el", float("inf"), r"'R_el' = inf"),
        ("kappa", 1.5, r"'kappa' = 1.5 .* \[0, 1\]"),
        ("D", -0.1, r"'D' = -0.1 .* \[0, inf\)"),
        ("a", "x", r"'a' must be a number"),
        ("damping_convention", "other", r"expected one of printed, textbook"),
    ],
)
def test_bad_values_name_field_value_and_range(name, value, match):
    with pytest.raises(ParameterError, match=match):
        BrakeParams().replace(**{name: value})


def test_unknown_name_lists_valid_ones():
    with pytest.raises(ParameterError, match="unknown parameter name.*'Crot'.*valid names.*C_rot"):
        BrakeParams().with_overrides(["Crot=1"])


def test_override_strings_and_errors():
    assert parse_overrides(["C_rot=1.5", "damping_convention=textbook", "c_x=none"]) == {
        "C_rot": 1.5, "damping_convention": "textbook", "c_x": None,
    }
    with pytest.raises(ParameterError, match="NAME=VALUE"):
        parse_overrides(["C_rot"])
    with pytest.raises(ParameterError, match="cannot read 'abc' as a number"):
        parse_overrides(["C_rot=abc"])


def test_toml_config_then_sets(tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text('[params]\nC_rot = 2.0\nu_src = 110\nfriction_law = "fit"\n')
    p = BrakeParams().with_overrides(["u_src=90"], cfg)
    assert (p.C_rot, p.u_src, p.friction_law) == (2.0, 90.0, "fit")
    bad = tmp_path / "bad.toml"
    bad.write_text("C_rott = 2\n")
    with pytest.raises(ParameterError, match="'C_rott'"):
        BrakeParams().with_overrides([], bad)
    with pytest.raises(ParameterError, match="does not exist"):
        BrakeParams().with_overrides([], tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("C_rot = = 2\n")
    with pytest.raises(ParameterError, match="not valid TOML"):
        BrakeParams().with_overrides([], broken)


def test_presets():
    assert set(PRESETS) >= {"thesis-ch4", "thesis-ch5"}
    ch5 = preset("thesis-ch5")
    assert (ch5.G, ch5.u_src, ch5.A, ch5.R_m0, ch5.D) == (1500.0, 120.0, 0.0036, 380_000.0, 0.01)
    with pytest.raises(ParameterError, match="preset 'nope' is unknown"):
        preset("nope")


def test_frozen_and_round_trip():
    p = BrakeParams()
    with pytest.raises(AttributeError):
        p.C_rot = 2.0  # type: ignore[misc]
    assert BrakeParams(**p.to_dict()) == p
    assert list(p.to_dict()) == field_names()
