"""Seed ensembles of the braking run (plant/frame/ensemble.py) and the brush lateral law."""

from __future__ import annotations

import numpy as np
import pytest

from plant.errors import ModelError, ParameterError
from plant.frame.ensemble import (
    SeedMember,
    band_envelopes,
    ensemble_stats,
    onset_ensemble,
    seed_members,
)
from plant.frame.linear_modes import frame_modes, mode_by_label
from plant.frame.model import FrameOptions, frame_model
from plant.frame.steady import frame_steady_state
from plant.presets import preset

P = preset("thesis-ch5-frame")


def test_seed_members_deterministic_and_bounded():
    a, b = seed_members(8, 3), seed_members(8, 3)
    assert a == b and a != seed_members(8, 4)
    y = np.array([m.y_rest_m for m in a])
    assert np.all((np.abs(y) >= 1e-7) & (np.abs(y) <= 1e-3))
    assert {np.sign(v) for v in y} == {-1.0, 1.0}  # both signs drawn in 8
    assert all(1e-8 <= m.nudge_m <= 1e-6 for m in a)
    assert all(m.nudge_m == 0.0 for m in seed_members(3, 0, nudge_range_m=(0.0, 0.0)))
    with pytest.raises(ParameterError, match="y_rest_m"):
        SeedMember(6e-3)
    with pytest.raises(ParameterError, match="n = 0"):
        seed_members(0)
    with pytest.raises(ParameterError, match="y_range_m"):
        seed_members(4, y_range_m=(1e-3, 1e-4))


def test_stats_median_range_and_missing_onsets():
    rows = [{k: float(v) for k, v in zip(("onset_kmh",), (x,))} for x in (20.0, np.nan, 30.0,
                                                                          25.0)]
    for r in rows:
        for k in ("onset_t", "envelope_max_kN", "envelope_max_kmh", "losses_total",
                  "losses_15_25", "losses_lt10", "env_15_25_kN", "env_lt10_kN",
                  "env_ratio_lt10", "lr_correlation"):
            r[k] = 1.0
    s = ensemble_stats(rows)
    assert s["onset_kmh"] == {"median": 25.0, "min": 20.0, "max": 30.0, "n": 3}
    assert s["losses_total"]["n"] == 4


class _Fake:
    def __init__(self, t, cols):
        self.t, self._c = t, cols

    def __getitem__(self, k):
        return self._c[k]


def test_band_envelopes_pick_the_speed_bands():
    t = np.arange(0.0, 8.0, 1e-3)
    v = np.clip(43.2 / 3.6 * (1 - t / 7.5), 0, None)
    amp = np.where(3.6 * v < 10, 1000.0, 3000.0)  # smaller below 10 km/h
    fa = 12e3 + amp * np.sqrt(2) * np.sin(2 * np.pi * 28 * t)
    env = band_envelopes(_Fake(t, {"v": v, "F_B_A": fa, "F_B_C": 12e3 + 0 * t}), 0.5, 7.0)
    assert env["15-25"] == pytest.approx(3000.0, rel=0.02)
    assert env["<10"] == pytest.approx(1000.0, rel=0.02)


@pytest.mark.slow
def test_short_ensemble_runs_and_reports():
    m = frame_model("original", P)
    # 2 s: the envelope windows start after the activation transient (0.5 s + settling)
    res = onset_ensemble(m, P, seed_members(2, 1), t_end=2.0, rtol=1e-5)
    d = res.as_dict()
    assert d["n_done"] == 2 and len(d["members"]) == 2
    assert all(np.isfinite(r["envelope_max_kN"]) for r in res.members)
    with pytest.raises(ParameterError, match="sets start"):
        onset_ensemble(m, P, seed_members(1), start="steady")


@pytest.mark.slow
def test_brush_lateral_law_tends_to_coulomb():
    """Brush law (FrameOptions.lateral_relaxation_m): same steady state as Coulomb
    (no lateral sliding there); eigenvalues -> Coulomb's as the relaxation length -> 0,
    and a long relaxation length removes lateral friction damping (Re asym2 rises)."""
    p = P.replace(v=20 / 3.6)
    base = frame_model("original", P)
    op0 = frame_steady_state(base, p)
    a0 = mode_by_label(frame_modes(base, op0), "asym2")
    res = {}
    for sig in (1e-6, 1e-2):
        m = frame_model("original", P, lateral_relaxation_m=sig)
        assert m.n_states == base.n_states + 8
        op = frame_steady_state(m, p, x0=np.r_[op0.x, np.zeros(8)])
        assert np.allclose(op.x[: base.n_states], op0.x, rtol=1e-6, atol=1e-9)
        res[sig] = mode_by_label(frame_modes(m, op), "asym2")
    assert res[1e-6].re == pytest.approx(a0.re, abs=0.02)
    assert res[1e-2].re > a0.re + 0.02  # beyond the tolerance of the equality above
    with pytest.raises(ModelError, match="lateral_relaxation_m"):
        FrameOptions(lateral_relaxation_m=-1.0)


def test_report_rows_read_the_stored_ensemble():
    from mtbctl.report.frame import _ensemble_rows

    rows = _ensemble_rows()
    assert [r.quantity.split(":")[0] for r in rows] == ["frame braking run"] * len(rows)
    on = rows[0]
    assert "of 8 seeds" in on.model and on.thesis.startswith("≈ 20")
    med = float(on.model.split()[0])
    assert 5.0 < med < 43.2  # an onset inside the run's speed range
