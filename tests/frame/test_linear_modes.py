"""Labelled linear modes of the four-magnet frame (plant/frame/linear_modes.py): the 28 Hz
mode's window (Fig. 5.3), the braking-state frequencies, the low-speed symmetric
instability and the chapter-6 designs. Each assertion cites the thesis result it checks
and the numbers this model gives (plant/frame/NOTES.md)."""

from __future__ import annotations

import pytest

from plant.frame.linear_modes import frame_modes, mode_by_label
from plant.frame.steady import frame_steady_state
from tests.frame._frame_cases import KMH, P, op_at, re_of


def test_asym2_unstable_window(models):
    # Thesis: Re(lambda_4) > 0 below ~70 km/h, max near 20 km/h, negative below ~10 km/h.
    # Here (kappa = 1): crossings ~65 and ~6.6 km/h, max ~3.4 1/s near 12 km/h.
    f = {v: re_of(models, "original", v, "asym2") for v in (72, 40, 15, 3)}
    assert all(25.0 < m.freq_hz < 31.0 for m in f.values())  # 28 Hz +- 10 %
    assert f[72].re < 0.0
    assert f[40].re > 0.5 and f[15].re > 0.5
    assert f[15].re > f[40].re  # grows towards the ~20 km/h range
    assert f[3].re < -1.0  # lateral friction damping ~ mu F_N / v recovers stability


def test_braking_state_frequencies(models):
    # Targets (thesis 2.3/5.2): asym1 ~8, sym1 ~18, asym2 ~28 Hz. Reached at 20 km/h:
    # lateral 8.5, asym1 11.3 (missed, plant/frame/NOTES.md), sym1 17.0, asym2 27.7 Hz.
    op = op_at(models, "original", 20)
    by = {m.label: m.freq_hz for m in frame_modes(models["original"], op)}
    assert by["sym1"] == pytest.approx(18.0, rel=0.10)
    assert by["asym2"] == pytest.approx(28.0, rel=0.10)
    assert 7.0 < by["lateral"] < 10.5
    assert 9.0 < by["asym1"] < 13.0


def test_low_speed_symmetric_instability(models):
    # Thesis 5.2: a symmetric mode (lambda_3, 18 Hz) becomes unstable at low speed, maximum
    # below 8 km/h where it exceeds Re(lambda_4). Here the signature sits in the 2nd
    # symmetric mode (31 Hz): unstable 16.1-4.1 km/h, +0.24 1/s at 8 km/h, > Re(asym2)
    # at 5 km/h (+0.15 vs -1.68); sym1 (17 Hz) stays stable (-0.45 at 8 km/h).
    # Sensitivity study: plant/frame/NOTES.md, experiments/frame/sym1_sensitivity.py.
    s30, s8, s5 = (re_of(models, "original", v, "sym2") for v in (30, 8, 5))
    assert s30.re < -0.2 and s8.re > 0.1 and s5.re > 0.0
    assert s8.freq_hz == pytest.approx(31.1, rel=0.05)
    assert s5.re > re_of(models, "original", 5, "asym2").re
    assert re_of(models, "original", 8, "sym1").re < 0.0  # not reproduced in sym1
    # Design 3 leaves it unchanged (symmetric modes, docs/model_notes.md); thesis 6.2.2: a small
    # unstable area remains for D3 at low speed
    # (solved here from the original's state, not through the op_at cache, whose
    # warm starts from the nearest cached speed would change the other tests' branches)
    op3 = frame_steady_state(models["d3"], P.replace(v=8 * KMH),
                             x0=op_at(models, "original", 8).x)
    s8_d3 = mode_by_label(frame_modes(models["d3"], op3), "sym2")
    assert s8_d3.re == pytest.approx(s8.re, rel=1e-6)


def test_design3_structural_oracle(models):
    # docs/model_notes.md: wiring leaves every left/right-symmetric mode unchanged (the mirror
    # A<->C, B<->D maps both netlists onto themselves and in the symmetric subspace every
    # loop carries the same current) -> equal to round-off.
    s0 = re_of(models, "original", 20, "sym1")
    s3 = re_of(models, "d3", 20, "sym1")
    assert s3.re == pytest.approx(s0.re, rel=1e-7)
    assert s3.freq_hz == pytest.approx(s0.freq_hz, rel=1e-9)
    # Design 3 makes asym2 stable where the original is unstable (thesis 6.2)
    a0, a3 = re_of(models, "original", 20, "asym2"), re_of(models, "d3", 20, "asym2")
    assert a0.re > 0.0 > a3.re
    # ... and close to all-parallel wiring (exact only with front/rear symmetry; our frame
    # has the stops and cylinders at the front only). At 20 km/h: original +2.61,
    # d3 -0.43, parallel -0.27 1/s: d3 lies within 10 % of the original-parallel distance.
    ap = re_of(models, "parallel", 20, "asym2")
    assert abs(a3.re - ap.re) < 0.1 * abs(a0.re - ap.re)


def test_design2_stable_with_higher_brake_force(models):
    # Thesis 6.2: Design 2 stable over 0-72 km/h with higher brake force.
    for v in (40, 20, 7):
        op = op_at(models, "d2", v)
        mr = max(m.re for m in frame_modes(models["d2"], op) if m.freq_hz < 60)
        assert mr < 0.0, f"d2 unstable at {v} km/h"
        assert op.outputs["F_B"] > op_at(models, "original", v).outputs["F_B"]


def test_design1_shifts_onset(models):
    # Thesis: Design 1 shrinks the unstable region. Here the onset moves from ~66 to
    # ~57 km/h (at 60 km/h: original +0.12, d1 -0.10 1/s) but the window reaches lower
    # (~4 km/h instead of ~6), plant/frame/NOTES.md.
    assert re_of(models, "original", 60, "asym2").re > 0.05
    assert re_of(models, "d1", 60, "asym2").re < -0.05
    # stiffer frame at equal mass: asym2 27.6 -> 29.8 Hz
    assert re_of(models, "d1", 60, "asym2").freq_hz > 1.05 * re_of(
        models, "original", 60, "asym2").freq_hz
