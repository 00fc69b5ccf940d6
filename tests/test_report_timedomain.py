"""Smoke test of the time-domain report section (quick mode)."""

from __future__ import annotations

from mtbctl.report_timedomain import timedomain_section


def test_section_writes_figures_and_numbers(tmp_path):
    s = timedomain_section(tmp_path, quick=True)
    names = {f.name for f in s.figures}
    assert names == {"td_time_history.png", "td_time_detail.png", "td_phase_portrait.png",
                     "td_energy.png", "td_bifurcation.png", "td_braking.png"}
    for f in s.figures:
        assert f.stat().st_size > 10_000
        assert f"({f.name})" in s.markdown
    assert s.numbers["hopf_type"] == "supercritical"
    assert abs(s.numbers["frequency_hz"] - 25.0) < 1.0  # NOTES.md: near 25 Hz
    assert s.numbers["critical_speed_kmh"]["double-series"] > \
        s.numbers["critical_speed_kmh"]["double-parallel"]
