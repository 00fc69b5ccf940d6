"""Mode labels of the tuned thesis-ch5 preset and of synthetic patterns."""

import numpy as np
import pytest

from plant.frame.assembly import assemble_frame
from plant.frame.modes import label_modes
from plant.frame.presets import PRESETS, TARGETS_HZ, FramePreset, braking_state_modes
from plant.frame.reduction import full_modes
from plant.frame.supports import BrakingSupports, magnetic_centring_stiffness

P = PRESETS["thesis-ch5"]


def _sgn(p):
    return tuple(int(np.sign(v)) for v in np.asarray(p) / p[0])


def test_tuned_preset_braking_state_modes():
    modes = braking_state_modes(P, 8)
    by = {m.label: m for m in modes}
    assert [m.label for m in modes[:4]] == ["lateral", "asym1", "sym1", "asym2"]
    # thesis 2.3 / 5.2 targets (±10 %) for sym1 and asym2
    assert by["sym1"].freq_hz == pytest.approx(TARGETS_HZ["sym1"], rel=0.10)
    assert by["asym2"].freq_hz == pytest.approx(TARGETS_HZ["asym2"], rel=0.10)
    # asym1 misses 8 Hz (magnetic centring floor, plant/frame/NOTES.md); regression value 11.34 Hz
    assert by["asym1"].freq_hz == pytest.approx(11.34, rel=0.02)
    # sign patterns in each side's own (outward-positive) convention, docs/model_notes.md
    assert _sgn(by["asym1"].pattern) == (1, -1, -1, 1)
    assert _sgn(by["asym2"].pattern) == (1, 1, -1, -1)
    assert _sgn(by["lateral"].pattern) == (1, 1, -1, -1)
    assert by["lateral"].strain_share < 0.05 < by["asym2"].strain_share
    assert _sgn(by["sym1"].pattern)[2] == 1  # left and right mirror each other


def test_lateral_mode_is_magnetic_centring_on_total_mass():
    model = assemble_frame(P.geometry, P.sections)
    k = magnetic_centring_stiffness()
    f_expected = np.sqrt(8 * k / model.total_mass) / (2 * np.pi)
    lat = next(m for m in braking_state_modes(P, 4) if m.label == "lateral")
    assert lat.freq_hz == pytest.approx(f_expected, rel=0.02)


def test_magnets_off_lateral_mode_disappears():
    off = FramePreset("off", sections=P.sections, supports=BrakingSupports(k_centring=0.0))
    f = [m.freq_hz for m in braking_state_modes(off, 8)]
    assert min(f) < 0.5  # free lateral translation without centring or lateral stops


def test_design1_scaling_raises_elastic_frequencies_by_sqrt_1_2():
    springs = [("stop_A", "x", 1e-12)]  # effectively free
    m0 = assemble_frame(P.geometry, P.sections)
    m1 = assemble_frame(P.geometry, P.sections.scaled(1.2))
    f0 = np.array([m.freq_hz for m in full_modes(m0, springs, 12)])[6:]
    f1 = np.array([m.freq_hz for m in full_modes(m1, springs, 12)])[6:]
    assert np.allclose(f1 / f0, np.sqrt(1.2), rtol=1e-5)


def test_label_modes_synthetic_patterns():
    # columns: rigid lateral, racking, mirror, front=rear elastic, vertical (no lateral)
    y = np.array([[1, 1, 1, 0.7, 0], [1, -1, 1, 1, 0], [1, 1, -1, 0.7, 0], [1, -1, -1, 1, 0]],
                 float)
    f = np.array([9.0, 11.0, 18.0, 28.0, 60.0])
    out = label_modes(f, y, y, np.array([0.8, 0.5, 0.5, 0.2, 0.0]),
                      np.array([0.0, 0.5, 0.5, 0.8, 0.9]))
    assert [m.label for m in out] == ["lateral", "asym1", "sym1", "asym2", "other"]
    with pytest.raises(ValueError, match="4 rows"):
        label_modes(f, y[:3], y[:3], f, f)
