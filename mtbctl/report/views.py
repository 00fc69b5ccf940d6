"""Report section "engineering views": Campbell diagram per design and the loop
frequency response of a designed controller (mtbctl/views.py), order 85.

The Campbell diagram is drawn for the four-magnet lever model (thesis-ch5-lever4:
original design and Design 3, 40 speeds from 5 to 80 km/h), the loop for the LQG voltage
controller of the single magnet (Table 4.1; current and stop-force measurements).
"""

from __future__ import annotations

import numpy as np

from mtbctl.report.registry import Comparison, ReportContext, SectionResult, register_section

__all__ = ["views"]


@register_section("views", "Campbell diagram and controller loop", 85)
def views(ctx: ReportContext) -> SectionResult:
    """Campbell diagram (lever model, original vs D3) and the LQG loop's Bode/Nyquist."""
    from controllers.linear_plant import linear_plant
    from controllers.observer import design_lqg
    from mtbctl.views import campbell_data, loop_frequency_data, plot_campbell, plot_loop
    from plant.presets import preset

    speeds = np.linspace(5.0, 80.0, ctx.n(40, 12))
    cd = campbell_data("four-magnet-lever", preset("thesis-ch5-lever4"), speeds,
                       ["original", "d3"])
    f1 = plot_campbell(cd, ctx.out / "views_campbell.png")
    lp = linear_plant("single", ctx.params, actuation="both")
    ctrl = design_lqg(lp, "voltage")
    fr = loop_frequency_data(ctrl, lp)
    f2 = plot_loop(fr, ctx.out / "views_loop_lqg.png",
                   f"{ctrl.name} on the single magnet: loop broken at the converter input")
    mg = ctrl.design_info["margins"]["u_cmd"]
    org, d3 = cd["designs"]["original"], cd["designs"]["d3"]
    v = np.asarray(cd["speeds_kmh"])
    z2 = np.asarray(org["asym2"]["damping_ratio"])
    z2_d3 = np.asarray(d3["asym2"]["damping_ratio"])
    md = ("Campbell diagram of the four-magnet lever model: the damped frequency and the "
          "damping ratio of every labelled mode against speed, original design (solid) "
          "and Design 3 (dashed; the symmetric modes coincide, as they must). The asym2 "
          f"damping ratio is lowest at {v[int(np.argmin(z2))]:.0f} km/h "
          f"({100 * z2.min():.2f} %) in the original and {100 * z2_d3.min():.2f} % with "
          "Design 3.\n\n"
          f"Loop of the LQG voltage controller (plant + Kalman predictor + LQR gain), "
          f"broken at the converter input: peak sensitivity Ms = {fr['u_cmd']['Ms']:.2f}, "
          f"stability margin min|1 + L| = {mg['sm']:.2f}; the gain may fall by "
          f"{-mg['gm_db']:.1f} dB before the loop destabilises (the open loop is "
          "unstable, so the gain margin is a lower one).\n")
    comps = [Comparison("D3: symmetric modes unchanged in the Campbell diagram",
                        str(bool(np.allclose(d3["sym1"]["freq_hz"], org["sym1"]["freq_hz"],
                                             rtol=1e-9))), "unchanged",
                        "docs/model_notes.md (structural facts)",
                        "as expected" if np.allclose(d3["sym1"]["freq_hz"],
                                                     org["sym1"]["freq_hz"], rtol=1e-9)
                        else "differs", kind="model")]
    return SectionResult("Campbell diagram and controller loop", md, [f1, f2], [], comps)
