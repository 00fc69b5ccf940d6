"""Demo section ``envelope``: passive design over an operating envelope (lever model).

A short version of ``mtbctl optimize`` (docs/envelope.md) on the four-magnet lever: the
original design's worst Re lambda over speed x mu level, the Pareto front of mean brake
force against the stability margin (free: stop lever factor and cylinder force), the
smallest change that removes the instability at no loss of brake force, and the
fixed-gain pressure LQR as the active alternative. No frame verification here (that is
``mtbctl optimize``'s job; it takes minutes).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from mtbctl.envelope.optimize import optimise_envelope
from mtbctl.envelope.results import plot_front
from mtbctl.envelope.spec import parse_envelope
from mtbctl.report.registry import ReportContext, SectionResult, register_section
from plant.atomic_io import atomic_savefig

DEMO_ENVELOPE = """\
[envelope]
name = "demo"
speed_kmh = [5.0, 10.0, 20.0, 40.0, 70.0]
mu_levels = ["mean", "high"]

[design]
wiring = ["original"]

[design.lever_factor]
bounds = [0.4, 1.0]

[design.F_cyl]
bounds = [2000.0, 6000.0]

[constraints]
margin = 0.5
pareto_margins = [0.5, 4.0, 8.0]
"""
"""The demo's envelope (lever model only)."""


@register_section("envelope", "Envelope-robust passive design (four-magnet lever)", 75)
def envelope_section(ctx: ReportContext) -> SectionResult:
    """Pareto front and smallest change over a small speed x mu envelope."""
    text = DEMO_ENVELOPE
    if ctx.resolution < 0.5:  # quick runs (tests): 3 speeds, the required margin only
        text = (text.replace("[5.0, 10.0, 20.0, 40.0, 70.0]", "[5.0, 20.0, 60.0]")
                .replace("[0.5, 4.0, 8.0]", "[0.5]"))
    spec = parse_envelope(text, "demo-envelope")
    res = optimise_envelope(spec)
    fig = plot_front(res)
    png = atomic_savefig(fig, ctx.out / "envelope_front.png", dpi=110)
    plt.close(fig)
    b = res["baseline"]
    rows = ["| design | margin required 1/s | F_B mean N | F_B / original | max Re 1/s | "
            "lever factor | F_cyl N |", "|---|---|---|---|---|---|---|",
            f"| original | - | {b.F_B_mean:.0f} | 1.000 | {b.max_re:+.2f} | 1.000 | "
            f"{b.theta['F_cyl']:.0f} |"]
    for label, pts in (("Pareto", [res["points"][i] for i in res["front"]]),
                       ("smallest change", res["min_change"])):
        for p in pts:
            rows.append(f"| {label} | {p.margin:g} | {p.F_B_mean:.0f} | "
                        f"{p.F_B_mean / b.F_B_mean:.3f} | {p.max_re:+.2f} | "
                        f"{p.theta['lever_factor']:.3f} | {p.theta['F_cyl']:.0f} |")
    md = (f"Grid: {', '.join(f'{v:g}' for v in spec.speeds_kmh)} km/h x mu "
          f"{', '.join(spec.mu_levels)} (preset thesis-ch5-lever4, v_eps = 0). The "
          f"original's largest Re lambda is {b.max_re:+.2f} 1/s at "
          f"{b.worst_point['speed_kmh']:g} km/h, {b.worst_point['mu_level']} mu. Free: the "
          "stop lever factor (0.4-1) and the cylinder force (2-6 kN); objective: mean "
          "steady brake force; constraint: max Re lambda <= -margin at every point (IPOPT, "
          "exact gradients; docs/envelope.md).\n\n" + "\n".join(rows) + "\n\n"
          f"Optimised in {res['wall_s']:.1f} s. `mtbctl optimize FILE` adds the wiring "
          "choice, the frame verification over e_z and the active alternatives.\n")
    return SectionResult("Envelope-robust passive design", md, figures=[png])
