"""Time-domain section of the ``mtbctl demo`` report.

:func:`timedomain_section` runs the chapter 4.3 analyses on the Table 4.1 models and
writes PNGs into an output directory: the run from rest (Figs. 4.5/4.6), the phase
portrait (Fig. 4.7), the energy bars (Figs. 4.10-4.13), the bifurcation diagram along
C_rot (beyond the thesis) and a braking manoeuvre (Figs. 2.7-2.9 analogue). It
returns the Markdown of the section with the measured numbers beside the thesis'.
The demo framework hooks it in; it depends only on ``plant`` and the plotting module.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mtbctl.report.timedomain_plots import (
    TRANSIENT_S,
    plot_bifurcation,
    plot_braking,
    plot_energy_bars,
    plot_phase_portrait,
    plot_time_history,
)
from plant.energy import energy_balance
from plant.hopf import hopf_analysis
from plant.limit_cycle import find_limit_cycle
from plant.models import get_model
from plant.params import BrakeParams
from plant.scenarios import Scenario, critical_speed, run_braking
from plant.units import kmh_to_ms

__all__ = ["TimedomainSection", "timedomain_section"]


@dataclass
class TimedomainSection:
    """Markdown, written figures and the key numbers of the section."""

    title: str
    markdown: str
    figures: list[Path] = field(default_factory=list)
    numbers: dict = field(default_factory=dict)


def timedomain_section(out_dir: str | Path, params: BrakeParams | None = None,
                       quick: bool = False) -> TimedomainSection:
    """Run the time-domain analyses and write the section's figures into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Directory for the PNGs (created).
    params : BrakeParams, optional
        Parameters (default Table 4.1, preset ``thesis-ch4``).
    quick : bool
        Fewer branch points and a shorter braking run (for CI smoke tests).

    Returns
    -------
    TimedomainSection
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    p = params or BrakeParams()
    m = get_model("single", p)
    figs: list[Path] = []

    lc, res = find_limit_cycle(m, p, t_end=10.0)
    figs.append(plot_time_history(res, out / "td_time_history.png",
                                  title="single magnet, voltage step at 0.3 s (Fig. 4.5)"))
    figs.append(plot_time_history(res, out / "td_time_detail.png", t_window=(1.0, 1.2),
                                  names=["alpha", "phi", "F_R", "F_Ay", "F_B"],
                                  title="detail while the amplitude grows (Fig. 4.6)"))
    figs.append(plot_phase_portrait(lc, out / "td_phase_portrait.png", res))
    eb = energy_balance(m, p, lc)
    figs.append(plot_energy_bars(eb, out / "td_energy.png"))
    hr = hopf_analysis(m, p, "C_rot", 0.9, 2.0, n_branch=6 if quick else 12, branch_to=1.0)
    figs.append(plot_bifurcation(hr, out / "td_bifurcation.png"))
    v_crit = {name: critical_speed(name, p)["critical_kmh"]
              for name in ("single", "double-series", "double-parallel")}
    # Demo braking: from 40 km/h at 0.4 m/s² down to 4 km/h, so the run spends long
    # enough below the critical speed for the growth to show (10 s below 24.6 km/h).
    v0_kmh, v_off_kmh = (30.0 if quick else 40.0), 4.0
    sc = Scenario(v0=kmh_to_ms(v0_kmh), decel=0.4 if not quick else 0.8,
                  v_off=kmh_to_ms(v_off_kmh))
    br = run_braking("single", p, sc)
    figs.append(plot_braking(br, out / "td_braking.png", v_crit_kmh=v_crit["single"]))

    ph = lc.phase_deg()
    amp = lc.amplitude
    h = hr.points[0]
    rel = eb.relative_residuals()
    numbers = {
        "frequency_hz": lc.frequency, "amplitude_alpha": amp["alpha"],
        "floquet_abs": [float(abs(x)) for x in lc.floquet], "phase_phi_deg": ph["phi"],
        "energy_terms": eb.terms, "energy_relative_residuals": rel,
        "hopf_C_rot": h.value, "hopf_type": h.type, "lyapunov": h.lyapunov_coefficient,
        "critical_speed_kmh": v_crit, "F_B_eq": br.metrics["F_B_eq"],
    }
    rows = "\n".join(
        f"| {n} | {eb.terms[n]:.4g} |" for n in
        ("E_mech_B", "E_el_src", "E_mech_R", "E_el_R", "E_mech_diss", "E_mag_eddy",
         "E_mech_ls", "E_el_coil"))
    floq = ", ".join(f"{abs(x):.4f}" for x in lc.floquet)
    md = f"""## Time domain: limit cycle, energy balance, Hopf bifurcation, braking

Run from rest with the voltage step at 0.3 s (Table 4.1, single magnet, CVODES):
![time history](td_time_history.png)
![detail](td_time_detail.png)

| quantity | this model | thesis (model notes: docs/model_notes.md) |
|---|---|---|
| limit-cycle frequency | {lc.frequency:.2f} Hz | near 25 Hz (Fig. 4.5) |
| amplitude of alpha (half p-p) | {amp['alpha']:.4g} rad | Fig. 4.5 |
| Floquet multipliers abs | {floq} | stable cycle (Fig. 4.7b) |
| phase of phi vs alpha | {ph['phi']:+.1f} deg | phi leads alpha (4.3.1) |
| phase of F_R vs alpha | {ph['F_R']:+.1f} deg | F_R leads alpha (4.3.1) |
| phase of F_A,y vs alpha | {ph['F_Ay']:+.1f} deg | nearly in phase (Fig. 4.6e) |
| phase of F_B vs alpha | {ph['F_B']:+.1f} deg | in phase (Fig. 2.6; F_B sign: model notes) |

![phase portrait](td_phase_portrait.png)

Energy per period ({lc.period * 1e3:.3f} ms), J, positive into the subsystem named;
relative residuals: mechanical {rel['mechanical']:.1e}, magnetic {rel['magnetic']:.1e},
electrical {rel['electrical']:.1e}, total {rel['total']:.1e}:

| term | J per period |
|---|---|
{rows}

![energy](td_energy.png)

Hopf bifurcation along C_rot: {h.value:.6f} ({h.type}, l1 = {h.lyapunov_coefficient:.3g},
{h.frequency_hz:.2f} Hz; the linear border of (4.17) is 1.57 here, 1.64 in the thesis).
The branch continued to C_rot = 1 reaches amplitude {hr.branch[-1].amplitude:.4g} rad.

![bifurcation](td_bifurcation.png)

Braking from {v0_kmh:.0f} km/h at {sc.decel:g} m/s², mean mu (2.3), brake off below
{v_off_kmh:.0f} km/h: F_B,eq (1.19) = {br.metrics['F_B_eq']:.0f} N, vibration RMS
{br.metrics['F_B_vib_rms']:.1f} N. Critical speeds (Hopf along v, fit (2.3)):
single {v_crit['single']:.1f} km/h, double parallel {v_crit['double-parallel']:.1f} km/h,
double series (asymmetric mode) {v_crit['double-series']:.1f} km/h. Above the critical
speed the vibration excited by switching on decays; below it the steady state is
unstable and the vibration grows towards the limit cycle (RMS per 1 km/h window, lower
left; windows within {TRANSIENT_S:g} s of switching are hollow and left out of the PSD).

![braking](td_braking.png)
"""
    return TimedomainSection("Time domain", md, figs,
                             {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                              for k, v in numbers.items()})
