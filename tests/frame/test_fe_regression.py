"""Beam model against an independent space-frame FE, and the magnetic centring's source.

The reference frequencies come from a separate space-frame FE program (not this code;
same geometry and section set ``ch5-2026``, magnets and brackets as exact rigid bodies),
which matched the bare frame's first 10 modes with MAC 1.0000 on all 20 compared modes
(docs/frame.md, "Beam-model regression").
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.linalg as sla

from plant.frame.assembly import assemble_frame, massless_condensation
from plant.frame.geometry import (
    MAGNETS,
    FrameGeometry,
    stiff_bracket_section,
    stiff_magnet_section,
)
from plant.frame.presets import PRESETS, SECTION_SETS, braking_state_modes
from plant.frame.supports import BrakingSupports, magnetic_centring_stiffness, support_stiffness
from plant.presets import preset

#: Free–free frame, first five elastic modes (Hz), independent FE.
FREE_HZ = (6.814, 10.148, 16.001, 32.867, 41.713)
#: Shaker BCs (vertical contacts 2e8 N/m at j1, j2, jZG; stops 5e7 N/m in x and y).
SHAKER_HZ = (2.571, 15.020, 23.247, 30.961, 36.930)
SHAKER_SPRINGS = [(f"{j}{c}", "z", 2e8) for j in MAGNETS for c in ("1", "2", "ZG")] + [
    (s, d, 5e7) for s in ("stop_A", "stop_C") for d in ("x", "y")]


def _freqs(model, springs, n):
    K = np.asarray(model.K) + support_stiffness(model, springs)
    T = massless_condensation(K, np.asarray(model.M))
    w2 = sla.eigh(T.T @ K @ T, T.T @ model.M @ T, eigvals_only=True, subset_by_index=(0, n - 1))
    return np.sqrt(np.clip(w2, 0.0, None)) / (2 * np.pi)


@pytest.fixture(scope="module")
def model():
    return assemble_frame(FrameGeometry(), SECTION_SETS["ch5-2026"])


def test_free_frame_matches_independent_fe(model):
    f = _freqs(model, [], 11)
    assert np.all(f[:6] < 0.01)  # six rigid-body modes
    # the references carry 4-5 digits: 2e-4 relative is their rounding
    np.testing.assert_allclose(f[6:11], FREE_HZ, rtol=2e-4)


def test_shaker_bcs_match_independent_fe(model):
    np.testing.assert_allclose(_freqs(model, SHAKER_SPRINGS, 5), SHAKER_HZ, rtol=3e-4)


def test_preset_uses_the_checked_sections():
    assert PRESETS["thesis-ch5"].sections == SECTION_SETS["ch5-2026"]


def test_elastic_magnet_segments_are_the_documented_softer_option():
    # The former stiff-but-elastic magnets/brackets sit 0.03-0.3 % below the rigid ones.
    soft = replace(SECTION_SETS["ch5-2026"], magnet=stiff_magnet_section(),
                   bracket=stiff_bracket_section())
    f = _freqs(assemble_frame(FrameGeometry(), soft), [], 11)[6:11]
    rel = f / np.array(FREE_HZ) - 1.0
    assert np.all(rel < -3e-4) and np.all(rel > -5e-3)


def test_centring_follows_the_parameters():
    p = preset("thesis-ch5")
    assert magnetic_centring_stiffness(p) == pytest.approx(1.860e5, rel=1e-3)
    # k ∝ φ² ∝ (N u / R_el)²: halving the voltage quarters it
    assert magnetic_centring_stiffness(p.replace(u_src=60.0)) == pytest.approx(
        0.25 * magnetic_centring_stiffness(p), rel=1e-12)
    # a wider pole area lowers the gap reluctance and raises φ, but k ∝ φ²/A
    k_a = magnetic_centring_stiffness(p.replace(A=0.005))
    phi = lambda A: 300 * 12 / (380000 + 1e-4 / (1.2566e-6 * A))  # noqa: E731
    assert k_a == pytest.approx(phi(0.005) ** 2 / (2 * 1.2566e-6 * 0.005) * 0.0021 / 1e-4,
                                rel=1e-9)
    assert BrakingSupports().centring(p.replace(A=0.005)) == k_a
    assert BrakingSupports(k_centring=1e5).centring(p.replace(A=0.005)) == 1e5


def test_magnetic_override_changes_braking_state_modes():
    fp = PRESETS["thesis-ch5"]
    base = {m.label: m.freq_hz for m in braking_state_modes(fp, 6, preset("thesis-ch5"))}
    weak = {m.label: m.freq_hz for m in braking_state_modes(
        fp, 6, preset("thesis-ch5").replace(u_src=60.0))}
    off = {m.label: m.freq_hz for m in braking_state_modes(
        replace(fp, supports=BrakingSupports(k_centring=0.0)), 8)}
    # lateral mode ∝ √k_c (rigid body on the centring springs): half the voltage, half f
    assert weak["lateral"] == pytest.approx(0.5 * base["lateral"], rel=0.02)
    assert weak["asym1"] < base["asym1"] - 3.0
    assert off["asym1"] < weak["asym1"]
    # and the default parameters are Table 5.1 (preset thesis-ch5)
    dflt = {m.label: m.freq_hz for m in braking_state_modes(fp, 6)}
    assert dflt == pytest.approx(base, rel=1e-12)


def test_thesis_shaker_case_and_bending_moment_criterion(model):
    from plant.frame.shaker import identify_modes, shaker_frequencies, shaker_supports

    sf = shaker_frequencies(model)
    # the 8 Hz type of Fig. 2.15 (rods in phase) is the racking mode, the 28 Hz type
    # (rods opposite) the third mode; both with L/R connecting beams in opposition
    assert sf["asym_8hz_type"] == pytest.approx(SHAKER_HZ[0], rel=3e-4)
    assert sf["asym_28hz_type"] == pytest.approx(SHAKER_HZ[2], rel=3e-4)
    assert sf["sym"] == pytest.approx(SHAKER_HZ[1], rel=3e-4)
    types = [m.thesis_type for m in identify_modes(model, shaker_supports().springs(), 4)]
    assert types == ["8 Hz type", "symmetric", "28 Hz type", "symmetric"]
    # the shaker case is exactly the BC set: same springs
    assert sorted(shaker_supports().springs()) == sorted(SHAKER_SPRINGS)
