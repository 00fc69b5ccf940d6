"""Report section: the four-magnet lever model against thesis chapters 5-6.

Re(lambda) of every sign-pattern mode against speed for the designs original, d1, d2,
d3 and parallel (preset ``thesis-ch5-lever4``: Tables 5.1/5.3, mean mu, calibrated
lateral-friction share kappa = 0.15, exact Coulomb law v_eps = 0), and the original
design with kappa = 0, 0.15 and 1. The numbers are set beside the Fig. 5.3 window and
the design findings of Figs. 6.5-6.9. This section uses its own preset; the report's
``--preset`` (chapter 4) does not apply. experiments/lever4/speed_sweep.py writes the
full study (both shape variants, every kappa) as PNG, CSV and JSON.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from mtbctl.report.registry import (
    Comparison,
    ReportContext,
    SectionResult,
    register_section,
    write_csv,
)
from plant.atomic_io import atomic_savefig
from plant.lever4 import KAPPA_CALIBRATED, four_magnet_lever_model
from plant.pattern_map import pattern_map, unstable_bands
from plant.presets import preset
from plant.units import kmh_to_ms

__all__ = ["lever4_designs"]

DESIGNS = ("original", "d1", "d2", "d3", "parallel")


def _band_text(bands) -> str:
    return "; ".join(f"{a:g}-{b:g}" for a, b in bands) or "stable"


@register_section("lever4", "Four-magnet lever model: designs and lateral friction "
                  "(ch. 5-6, Figs. 5.3, 6.5-6.9)", 60)
def lever4_designs(ctx: ReportContext) -> SectionResult:
    """Speed sweeps of the four-magnet lever per design and lateral-friction share."""
    base = preset("thesis-ch5-lever4").replace(v_eps=0.0)
    kappa = KAPPA_CALIBRATED["inphase"]
    speeds = np.linspace(1.0, 120.0, ctx.n(239, 41))
    v = kmh_to_ms(speeds)
    maps = {}
    for d in DESIGNS:
        model = four_magnet_lever_model(base, d)
        maps[d] = pattern_map(model, base, {"kappa": [0.0, kappa, 1.0], "v": v})
    pats = maps["original"].patterns
    j2 = pats.index("asym2")

    # figure 1: asym2 per design at the calibrated kappa; figure 2: original per kappa
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    for d in DESIGNS:
        axes[0].plot(speeds, maps[d].re[1, :, j2], label=d if d != "parallel" else
                     "parallel (= d3 for asym2)", ls="--" if d == "parallel" else "-")
    for k, (name, kv) in enumerate((("none", 0.0), ("default", kappa), ("full", 1.0))):
        axes[1].plot(speeds, maps["original"].re[k, :, j2], label=f"kappa = {kv:g} ({name})")
    for ax, title in zip(axes, (f"asym2 (28 Hz frame mode), kappa = {kappa:g}",
                                "original design, asym2"), strict=True):
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel("speed (km/h)")
        ax.set_ylabel("Re(lambda) (1/s)")
        ax.set_title(title)
        ax.set_ylim(-8, 10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    png = atomic_savefig(fig, ctx.out / "lever4_asym2.png", dpi=110)
    plt.close(fig)
    header, cols = ["speed_kmh"], [speeds]
    for d in DESIGNS:
        for j, mode in enumerate(pats):
            header.append(f"re_{d}_{mode}")
            cols.append(maps[d].re[1, :, j])
    csv = write_csv(ctx.out / "lever4_re_vs_speed.csv", header, cols)

    bands = {d: {m: unstable_bands(speeds, maps[d].re[1, :, j]) for j, m in enumerate(pats)}
             for d in DESIGNS}
    peak = {d: {m: float(np.nanmax(maps[d].re[1, :, j])) for j, m in enumerate(pats)}
            for d in DESIGNS}
    rows = ["| design | " + " | ".join(pats) + " |", "|---" * (len(pats) + 1) + "|"]
    for d in DESIGNS:
        rows.append(f"| {d} | " + " | ".join(
            f"{_band_text(bands[d][m])} ({peak[d][m]:.2f})" for m in pats) + " |")
    md = (f"Unstable speed bands (km/h) and max Re(lambda) (1/s) per mode, preset "
          f"thesis-ch5-lever4 (kappa = {kappa:g}, inphase symmetric mode), 1-120 km/h:\n\n"
          + "\n".join(rows) + "\n")

    b = bands["original"]["asym2"]
    lo, hi = (b[0][0], b[-1][1]) if b else (float("nan"), float("nan"))
    pk = float(speeds[np.nanargmax(maps["original"].re[1, :, j2])])
    re0 = maps["original"].re[0, :, j2]
    width = {d: sum(e - s for s, e in bands[d]["asym2"]) for d in DESIGNS}
    d2_max = max(peak["d2"].values())
    sym_same = all(
        np.allclose(maps["d3"].re[1, :, pats.index(m)], maps["original"].re[1, :, pats.index(m)],
                    rtol=1e-9, atol=1e-12)
        for m in ("sym1", "sym2"))
    comps = [
        Comparison("asym2 unstable below (km/h)", f"{hi:.1f}", "≈ 70", "Fig. 5.3",
                   "NOT reproduced (no kappa places both edges; the counterphase "
                   "symmetric-mode variant comes closer, docs/lever4.md)"
                   if abs(hi - 70) > 20 else "reproduced"),
        Comparison("asym2 peak (km/h)", f"{pk:.1f}", "≈ 20", "Fig. 5.3",
                   "reproduced" if abs(pk - 20) <= 5 else "NOT reproduced"),
        Comparison("asym2 stable again below (km/h)", f"{lo:.1f}", "≈ 10", "Fig. 5.3",
                   "reproduced (calibrated through kappa)" if abs(lo - 10) <= 2
                   else "NOT reproduced"),
        Comparison("kappa = 0: asym2 rises monotonically as speed falls",
                   str(bool(np.all(np.diff(re0[::-1]) > 0))), "-",
                   "docs/model_notes.md (lateral friction share)",
                   "as expected" if np.all(np.diff(re0[::-1]) > 0) else "differs",
                   kind="model"),
        Comparison("D1: asym2 unstable band width (km/h)",
                   f"{width['d1']:.1f} vs {width['original']:.1f}", "smaller than original",
                   "Fig. 6.5(b)", "reproduced" if width["d1"] < width["original"]
                   else "NOT reproduced"),
        Comparison("D2: largest Re(lambda) of all modes (1/s)", f"{d2_max:.2f}",
                   "< 0 (stable everywhere)", "Figs. 6.5(c), 6.8",
                   "reproduced" if d2_max < 0 else "NOT reproduced"),
        Comparison("D3: max Re(lambda) asym2 (1/s)",
                   f"{peak['d3']['asym2']:.3f} (original {peak['original']['asym2']:.3f})",
                   "reduced, negative", "Fig. 6.9",
                   "reproduced" if peak["d3"]["asym2"] < 0 else
                   "partly: reduced to all-parallel, a small band remains"),
        Comparison("D3: symmetric modes unchanged", str(sym_same), "unchanged",
                   "Fig. 6.9", "reproduced" if sym_same else "NOT reproduced"),
        Comparison("asym1 (8 Hz frame mode) stable", _band_text(bands["original"]["asym1"]),
                   "stable (λ2 < 0)", "Fig. 6.6",
                   "reproduced" if not bands["original"]["asym1"] else
                   "NOT reproduced (lever-model limitation, docs/model_notes.md)"),
    ]
    return SectionResult(
        "Four-magnet lever model: designs and lateral friction", md, [png], [csv], comps,
    )
