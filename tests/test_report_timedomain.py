"""The time-domain report section (quick mode): its numbers, and the report shows them."""

from __future__ import annotations

import pytest

from mtbctl.report.registry import load_sections
from mtbctl.report.timedomain_analysis import timedomain_section
from plant.params import BrakeParams
from plant.scenarios import critical_speed

FIGURES = ("td_time_history.png", "td_time_detail.png", "td_phase_portrait.png",
           "td_energy.png", "td_bifurcation.png", "td_braking.png")
INPUTS = ("E_el_src", "E_mech_B")  # Fig. 4.13: the two inputs over one period
LOSSES = ("E_el_R", "E_mech_diss", "E_mag_eddy", "E_mech_R")


@pytest.mark.slow
def test_section_numbers_figures_and_markdown(tmp_path):
    assert "timedomain" in {s.key for s in load_sections()}
    p = BrakeParams()
    sec = timedomain_section(tmp_path, p, quick=True)
    n = sec.numbers
    # the Table 4.1 limit cycle (pinned to 1e-6 by tests/test_energy.py from shooting at
    # 1e-12): about 25 Hz, docs/model_notes.md
    assert n["frequency_hz"] == pytest.approx(25.34706435, rel=1e-5)
    assert n["amplitude_alpha"] == pytest.approx(0.0245364636, rel=1e-4)
    assert sorted(abs(x) for x in n["floquet_abs"])[-1] == pytest.approx(1.0, abs=1e-3)
    assert n["phase_phi_deg"] > 0  # phi leads alpha (4.3.1)
    terms = n["energy_terms"]
    assert all(terms[k] > 0 for k in INPUTS)
    assert all(terms[k] < 0 for k in LOSSES), terms
    assert max(abs(v) for v in n["energy_relative_residuals"].values()) < 1e-6
    assert n["hopf_type"] == "supercritical" and n["lyapunov"] < 0
    assert 1.5 < n["hopf_C_rot"] < 1.7  # (4.17) border 1.64; docs/model_notes.md: 1.57
    vc = n["critical_speed_kmh"]
    assert vc["single"] == pytest.approx(critical_speed("single", p)["critical_kmh"],
                                         rel=1e-12)
    assert vc["double-parallel"] == pytest.approx(vc["single"], rel=1e-9)  # = single (4.4)
    assert vc["double-series"] > vc["single"] + 10.0  # series less stable (4.4)
    assert n["F_B_eq"] > 0
    for name in FIGURES:
        assert (tmp_path / name).stat().st_size > 10_000
        assert f"({name})" in sec.markdown
    # the Markdown shows these numbers, not other ones
    assert f"{n['frequency_hz']:.2f} Hz" in sec.markdown
    assert f"single {vc['single']:.1f} km/h" in sec.markdown
