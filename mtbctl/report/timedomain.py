"""Report section: time domain (limit cycle, energy balance, Hopf, braking), order 55.

A thin adapter registering :func:`mtbctl.report.timedomain_analysis.timedomain_section` with the
report registry; ``ctx.resolution < 1`` selects its quick mode (fewer branch points,
shorter braking run).
"""

from __future__ import annotations

from mtbctl.report.registry import Comparison, ReportContext, SectionResult, register_section
from mtbctl.report.timedomain_analysis import timedomain_section

__all__ = ["timedomain"]


@register_section("timedomain", "Time domain: limit cycle, energy balance, Hopf, braking", 55)
def timedomain(ctx: ReportContext) -> SectionResult:
    """Run the time-domain analyses at ``ctx.params`` and compare with the thesis."""
    sec = timedomain_section(ctx.out, ctx.params, quick=ctx.resolution < 1.0)
    n = sec.numbers
    vc = n["critical_speed_kmh"]
    terms = n["energy_terms"]
    inputs = sorted(k for k in ("E_mech_B", "E_mech_R", "E_mech_diss", "E_mag_eddy",
                                "E_el_src", "E_el_R") if terms[k] > 0)
    comps = [
        Comparison("limit-cycle frequency (single)", f"{n['frequency_hz']:.2f} Hz",
                   "near 25 Hz", "docs/model_notes.md, Fig. 4.5",
                   "ok" if abs(n["frequency_hz"] - 25.0) < 1.5 else "differs"),
        Comparison("phase of phi vs alpha", f"{n['phase_phi_deg']:+.0f} deg", "phi leads",
                   "4.3.1, Fig. 4.6", "ok" if n["phase_phi_deg"] > 0 else "differs"),
        Comparison("energy inputs over one period", ", ".join(inputs),
                   "E_el_src, E_mech_B", "Fig. 4.13",
                   "ok" if inputs == ["E_el_src", "E_mech_B"] else "differs"),
        Comparison("Hopf point along C_rot (single)", f"{n['hopf_C_rot']:.4f} ({n['hopf_type']})",
                   "1.64 (linear border)", "(4.17), Fig. 4.2; docs/model_notes.md: 1.57",
                   "read-off difference (docs/model_notes.md)"),
        Comparison("critical speed, series vs parallel", f"{vc['double-series']:.1f} vs "
                   f"{vc['double-parallel']:.1f} km/h", "series less stable", "4.4",
                   "ok" if vc["double-series"] > vc["double-parallel"] else "differs"),
    ]
    return SectionResult(sec.title, sec.markdown.split("\n", 1)[1], figures=[],
                         files=[], comparisons=comps)
