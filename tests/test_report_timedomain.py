"""Smoke test of the time-domain report section (quick mode) through the registry."""

from __future__ import annotations

import pytest

from mtbctl.report.registry import ReportContext, build_report, load_sections

FIGURES = ("td_time_history.png", "td_time_detail.png", "td_phase_portrait.png",
           "td_energy.png", "td_bifurcation.png", "td_braking.png")


@pytest.mark.slow
def test_section_is_registered_and_writes_its_figures(tmp_path):
    assert "timedomain" in {s.key for s in load_sections()}
    path = build_report(ReportContext(out=tmp_path, resolution=0.2), ["timedomain"],
                        progress=False)
    text = path.read_text()
    assert "## Time domain" in text
    for name in FIGURES:
        assert (tmp_path / name).stat().st_size > 10_000
        assert f"({name})" in text
    # thesis statements the section checks (Fig. 4.13, 4.3.1, 4.4; NOTES.md 25 Hz)
    assert "| energy inputs over one period | E_el_src, E_mech_B |" in text
    assert "| limit-cycle frequency (single) | 25.35 Hz | near 25 Hz |" in text
    assert "supercritical" in text
    assert "| critical speed, series vs parallel | 43.8 vs 24.6 km/h" in text
