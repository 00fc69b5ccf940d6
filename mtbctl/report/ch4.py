"""Chapter-4 studies: each reproduces a thesis figure as PNG + CSV + comparison table.

Each ``fig4_*`` function takes a :class:`~mtbctl.report.registry.ReportContext`, writes
its files into ``ctx.out`` and returns a :class:`~mtbctl.report.registry.SectionResult`
with the numbers beside the thesis values. They are registered as sections of the
``mtbctl demo`` report, and ``experiments/ch4/fig4_*.py`` run them one by one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from mtbctl.report.plots import plot_curves, plot_map, plot_rootlocus, plot_roots, save
from mtbctl.report.registry import (
    Comparison,
    ReportContext,
    SectionResult,
    register_section,
    write_csv,
)
from plant import derived, magnetic
from plant.borders import find_borders
from plant.friction import mu_fit, mu_fit_slope
from plant.grid import param_grid
from plant.maps import stability_map
from plant.models import get_model
from plant.rootlocus import root_locus
from plant.scenarios import critical_speed
from plant.stability import analyse
from plant.sweep import evaluate_grid
from plant.units import kmh_to_ms

__all__ = [
    "MAP_SPECS",
    "fig4_1",
    "fig4_2",
    "fig4_3",
    "fig4_4",
    "fig4_14",
    "fig4_16",
    "line_fit_residual",
]


def _pct(model: float, thesis: float) -> str:
    return f"{100.0 * (model - thesis) / thesis:+.1f} %"


@register_section("fig4_1", "Roots of the single-magnet model at C_rot = 1 (Fig. 4.1)", 10)
def fig4_1(ctx: ReportContext) -> SectionResult:
    """Eigenvalues at Table 4.1 (Fig. 4.1): one negative real root, an unstable pair."""
    p = ctx.params
    rep = analyse(get_model("single", p), p)
    d = rep.as_dict()
    fig = plot_roots(d["eigenvalues"], "Fig. 4.1: roots of the single-magnet model",
                     ctx.out / "fig4_1_roots.png")
    ev = d["eigenvalues"]
    csv = write_csv(ctx.out / "fig4_1_roots.csv", ["re", "im", "freq_hz", "label"],
                    [[e["re"] for e in ev], [e["im"] for e in ev], [e["freq_hz"] for e in ev],
                     [e["label"] for e in ev]])
    real = [e for e in ev if e["label"] == "real"]
    pair = [e for e in ev if e["label"] != "real" and e["im"] > 0]
    rows = ["| λ | Re (1/s) | Im (1/s) | f (Hz) | damping ratio | label |",
            "|---|---|---|---|---|---|"]
    for i, e in enumerate(ev):
        rows.append(f"| λ{i + 1} | {e['re']:.4f} | {e['im']:.3f} | {e['freq_hz']:.2f} | "
                    f"{e['damping_ratio']:.4f} | {e['label']} |")
    coeffs = "\n".join(f"- {k} = {v:.6g}" for k, v in d["coefficients"].items())
    md = ("Eigenvalues of the AD linearisation at the steady state "
          f"(alpha = {d['steady_state']['alpha']:.5g} rad, "
          f"phi = {d['steady_state']['phi']:.5g} Wb):\n\n" + "\n".join(rows)
          + "\n\nCoefficients read off the AD matrix (4.4)-(4.9):\n\n" + coeffs + "\n")
    comps = [
        Comparison("real root λ1 (1/s)", f"{real[0]['re']:.2f}", "< 0",
                   "Fig. 4.1", "reproduced" if real[0]["re"] < 0 else "NOT reproduced"),
        Comparison("complex pair Re λ2 (1/s)", f"{pair[0]['re']:.3f}", "> 0 (unstable)",
                   "Fig. 4.1", "reproduced" if pair[0]["re"] > 0 else "NOT reproduced"),
        Comparison("complex pair frequency (Hz)", f"{pair[0]['freq_hz']:.1f}",
                   "≈ 26 (self-excited ~25-28 Hz)", "Fig. 4.1, 2.3", "reproduced"
                   if 20 < pair[0]["freq_hz"] < 32 else "NOT reproduced"),
    ]
    return SectionResult("Fig. 4.1: roots at C_rot = 1", md, [fig], [csv], comps)


def _single_sweep(ctx: ReportContext, C: np.ndarray) -> dict:
    """Steady state, coefficients and criteria of the single model over C_rot."""
    p = ctx.params
    m = get_model("single", p)
    grid = param_grid(p, {"C_rot": C})
    ev = evaluate_grid(m, grid)
    x = ev.batch.x
    alpha, phi = x[:, 0], x[:, 2]
    l, a_hyp, b_hyp = p.l, p.a_hyp, p.b_hyp
    s = magnetic.air_gap(l * alpha, p.z0, a_hyp, b_hyp, p.a_hyp0)
    ds_da = l * magnetic.air_gap_dy(l * alpha, a_hyp, b_hyp)
    I = derived.inertia(p.m_MG, p.a)
    d_rot = derived.rotational_damping(p.D, derived.rotational_stiffness(C, p.c_rot0), I,
                                       p.damping_convention)
    c = ev.coefficients
    a22_term = c["a22"] * (c["a21"] + c["a22"] * c["a33"] + c["a33"] ** 2)
    return {
        "C_rot": C, "alpha": alpha, "phi": phi, "s": s, "ds_dalpha": ds_da, "d_rot": d_rot,
        "monotone_4_16": ev.criteria["monotone"], "oscillatory_4_17": ev.criteria["oscillatory"],
        "a21": c["a21"], "a22": c["a22"], "a23": c["a23"], "a31": c["a31"], "a33": c["a33"],
        "a21_a33": c["a21"] * c["a33"], "minus_a23_a31": -c["a23"] * c["a31"],
        "a23_a31": c["a23"] * c["a31"], "a22_term": a22_term,
    }


CURVE_LABELS: dict[str, tuple[str, str]] = {
    "alpha": ("steady deflection α", "α (rad)"),
    "phi": ("steady flux φ", "φ (Wb)"),
    "s": ("air gap s (3.11)", "s (m)"),
    "ds_dalpha": ("air-gap slope ∂s/∂α", "∂s/∂α (m/rad)"),
    "d_rot": ("rotational damping d_rot = 2 ω0 D", "d_rot (N m s/rad)"),
    "monotone_4_16": ("(4.16) monotone criterion (> 0 stable)", "a21 a33 − a23 a31 (1/s³)"),
    "oscillatory_4_17": ("(4.17) oscillatory criterion (> 0 stable)", "(4.17) (1/s³)"),
    "a21": ("a21 (stiffness)", "a21 (1/s²)"),
    "a22": ("a22 (damping)", "a22 (1/s)"),
    "a23": ("a23 (flux → moment)", "a23 (rad/(Wb s²))"),
    "a31": ("a31 (deflection → flux)", "a31 (Wb/(rad s))"),
    "a33": ("a33 (flux decay)", "a33 (1/s)"),
    "a21_a33": ("addend a21 a33 of (4.16)", "a21 a33 (1/s³)"),
    "minus_a23_a31": ("addend −a23 a31 of (4.16)", "−a23 a31 (1/s³)"),
    "a23_a31": ("addend a23 a31 of (4.17)", "a23 a31 (1/s³)"),
    "a22_term": ("addend a22 (a21 + a22 a33 + a33²) of (4.17)", "(1/s³)"),
}
"""Panel title and y label (with unit) of every curve of Figs. 4.2/4.3. States
(α rad, ω rad/s, φ Wb): ω̇ = −a21 α − a22 ω − a23 φ, φ̇ = −a31 α − a33 φ."""


@register_section("fig4_2", "Steady state and criteria against C_rot (Fig. 4.2)", 20)
def fig4_2(ctx: ReportContext) -> SectionResult:
    """Fig. 4.2 and the borders of (4.17) and (4.16) over C_rot."""
    p = ctx.params
    m = get_model("single", p)
    C = np.linspace(0.1, 3.0, ctx.n(146))
    d = _single_sweep(ctx, C)
    keys = ("alpha", "phi", "s", "ds_dalpha", "d_rot", "monotone_4_16", "oscillatory_4_17")
    osc = find_borders(m, p, "C_rot", 0.5, 3.0, "oscillatory").crossings
    mono = find_borders(m, p, "C_rot", 0.5, 3.0, "monotone")
    osc_v = osc[0] if osc else float("nan")
    fig = plot_curves(C, {k: d[k] for k in keys}, "C_rot (-)",
                      ctx.out / "fig4_2_criteria.png",
                      f"Fig. 4.2: steady state and criteria (4.16)/(4.17) vs C_rot "
                      f"(dashed: (4.17) border {osc_v:.3f}; thesis 1.64)",
                      marks={f"(4.17) border {osc_v:.3f}": osc_v}, labels=CURVE_LABELS)
    csv = write_csv(ctx.out / "fig4_2.csv", ["C_rot", *keys], [C, *(d[k] for k in keys)])
    comps = [
        Comparison("(4.17) changes sign at C_rot", f"{osc_v:.4f}", "1.64", "Fig. 4.2(g)",
                   f"{_pct(osc_v, 1.64)} (within 5 %)" if abs(osc_v / 1.64 - 1) < 0.05
                   else f"NOT within 5 %: {_pct(osc_v, 1.64)}"),
        Comparison("(4.16) on [0.5, 3]", f"min {np.nanmin(mono.values):.4g} > 0"
                   if not mono.crossings else f"sign change at {mono.crossings}",
                   "> 0 everywhere", "Fig. 4.2(f)",
                   "reproduced" if not mono.crossings and np.nanmin(mono.values) > 0
                   else "NOT reproduced"),
    ]
    md = ("The damping ratio D is held constant, so d_rot = 2 ω0 D grows with C_rot "
          "(4.19). Borders by bracketing and brentq on the coefficients read off the AD "
          "matrix. (4.17) is negative (oscillatory instability) below the border and "
          "positive above; (4.16) stays positive. The border lies at "
          f"{osc_v:.4f} instead of the printed 1.64 (docs/model_notes.md: 1.57 under the canonical "
          "reading of Table 4.1).\n")
    return SectionResult("Fig. 4.2: steady state and criteria vs C_rot", md, [fig], [csv],
                         comps)


@register_section("fig4_3", "Coefficients a_ij against C_rot (Fig. 4.3)", 25)
def fig4_3(ctx: ReportContext) -> SectionResult:
    """Fig. 4.3: coefficients and addends of the criteria; the a22 border."""
    p = ctx.params
    m = get_model("single", p)
    C = np.linspace(0.1, 3.0, ctx.n(146))
    d = _single_sweep(ctx, C)
    keys = ("a21", "a22", "a23", "a31", "a33", "a21_a33", "minus_a23_a31", "a23_a31",
            "a22_term")
    a22 = find_borders(m, p, "C_rot", 0.05, 3.0, "a22").crossings
    a22_v = a22[0] if a22 else float("nan")
    fig = plot_curves(C, {k: d[k] for k in keys}, "C_rot (-)",
                      ctx.out / "fig4_3_coefficients.png",
                      "Fig. 4.3: coefficients a_ij and addends of the criteria vs C_rot "
                      f"(dashed: a22 = 0 at {a22_v:.3f}; thesis prints 0.62)",
                      marks={f"a22 = 0 at {a22_v:.3f}": a22_v}, labels=CURVE_LABELS)
    csv = write_csv(ctx.out / "fig4_3.csv", ["C_rot", *keys], [C, *(d[k] for k in keys)])
    signs = (np.all(d["a23"] < 0) and np.all(d["a31"] > 0) and np.all(d["a21"] > 0)
             and np.all(d["a33"] > 0))
    comps = [
        Comparison("a22 < 0 below C_rot", f"{a22_v:.4f}", "0.62", "Fig. 4.3(b)",
                   "not reproduced by any reading of Table 4.1 (docs/model_notes.md)"),
        Comparison("signs a21 > 0, a23 < 0, a31 > 0, a33 > 0", "yes" if signs else "no",
                   "a23 negative, a31 positive", "Fig. 4.3(c,d)",
                   "reproduced" if signs else "NOT reproduced"),
    ]
    md = ("The a22 sign change lies at C_rot ≈ "
          f"{a22_v:.3f}, not at 0.62 as printed: with Table 4.1 the friction-slope term "
          "φ²a²k_μ/(μ0A) is small against d_rot = 2 ω0 D except at very low stiffness "
          "(docs/model_notes.md; no parameter is tuned to force 0.62). a23 is negative "
          "(∂s/∂α < 2aμ̃_G), a31 positive, a33 nearly constant.\n")
    return SectionResult("Fig. 4.3: coefficients vs C_rot", md, [fig], [csv], comps)


MAP_SPECS: dict[str, tuple[str, tuple[float, float], str]] = {
    "a": ("d_rot", (0.0, 20.0), "d_rot (N m s/rad)"),
    "b": ("C_rot", (0.3, 3.0), "C_rot (-)"),
    "c": ("l", (0.05, 0.6), "l (m)"),
    "d": ("a", (0.05, 0.3), "a (m)"),
    "e": ("mu_G", (0.05, 0.45), "mu_G (-)"),
}
"""Fig. 4.4 panels: x axis, range and label (y axis k_mu in all)."""

K_MU_RANGE = (-0.06, 0.06)


def line_fit_residual(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Least-squares line y = k x + c; returns (k, c, max |residual| / range of y)."""
    ok = np.isfinite(y)
    k, c = np.polyfit(x[ok], y[ok], 1)
    r = np.max(np.abs(y[ok] - (k * x[ok] + c)))
    return float(k), float(c), float(r / max(np.ptp(y[ok]), 1e-300))


def _monotone_share(b: np.ndarray, increasing: bool) -> float:
    d = np.diff(b[np.isfinite(b)])
    return float(np.mean(d > 0) if increasing else np.mean(d < 0)) if d.size else 0.0


@register_section("fig4_4", "Stability maps (Fig. 4.4)", 30)
def fig4_4(ctx: ReportContext) -> SectionResult:
    """The five maps k_mu vs d_rot, C_rot, l, a, mu_G with the fit (2.3) in (e)."""
    p = ctx.params
    m = get_model("single", p)
    nx, ny = ctx.n(121), ctx.n(121)
    kmu = np.linspace(*K_MU_RANGE, ny)
    figs, files, comps = [], [], []
    borders = {}
    defaults = {"d_rot": p.d_rot, "C_rot": p.C_rot, "l": p.l, "a": p.a, "mu_G": p.mu_G}
    crit = critical_speed("single", p, "mean", lo_kmh=0.5)["crossings_kmh"]
    for key, (xname, xr, xlabel) in MAP_SPECS.items():
        xv = np.linspace(*xr, nx)
        smap = stability_map(m, p, (xname, xv), ("k_mu", kmu))
        by = smap.border_y()
        borders[key] = (xv, by)
        extra: list[tuple[Any, ...]] = [((defaults[xname],) * 2, K_MU_RANGE, "Table 4.1 value",
                  {"ls": ":", "color": "0.3"})]
        markers = []
        if key == "e":
            v = kmh_to_ms(np.linspace(0.0, 150.0, 300))
            extra.append((mu_fit(v, "mean"), mu_fit_slope(v, "mean"), "fit (2.3), mean"))
            for vc in crit:
                vms = kmh_to_ms(vc)
                markers.append((mu_fit(vms, "mean"), mu_fit_slope(vms, "mean"),
                                f"critical speed {vc:.1f} km/h"))
        figs.append(plot_map(smap, ctx.out / f"fig4_4{key}_map_{xname}.png",
                             f"Fig. 4.4({key}): k_mu vs {xname}", xlabel, "k_mu (s/m)",
                             extra, markers))
        X, Y = np.meshgrid(smap.x, smap.y)
        files.append(write_csv(ctx.out / f"fig4_4{key}_map_{xname}.csv",
                               [xname, "k_mu", "max_re", "stable"],
                               [X.ravel(), Y.ravel(), smap.max_re.ravel(),
                                smap.stable.ravel().astype(float)]))
    xa, ba = borders["a"]
    k, _c, res = line_fit_residual(xa, ba)
    comps.append(Comparison("(a) border k_mu(d_rot)", f"straight line, slope {k:.4g} s/m per "
                            f"N m s/rad, max deviation {res:.1e} of its range",
                            "linear relationship", "Fig. 4.4(a)",
                            "reproduced" if res < 1e-2 else "NOT reproduced"))
    for key, what, inc, thesis in (
        ("b", "C_rot", False, "stiffness stabilises"),
        ("d", "a", True, "small a stabilises"),
        ("e", "mu_G", True, "high mu_G destabilises"),
    ):
        xv, bv = borders[key]
        share = _monotone_share(bv, inc)
        comps.append(Comparison(
            f"({key}) border k_mu vs {what}",
            f"{'rises' if inc else 'falls'} on {100 * share:.0f} % of the steps", thesis,
            f"Fig. 4.4({key})", "reproduced" if share > 0.9 else "NOT reproduced"))
    xl, bl = borders["c"]
    j = int(np.argmin(np.abs(xl - p.l)))
    slope_l = (bl[j + 1] - bl[j - 1]) / (xl[j + 1] - xl[j - 1]) if 0 < j < len(xl) - 1 \
        else float("nan")
    comps.append(Comparison("(c) d(border k_mu)/dl at l = 0.337 m", f"{slope_l:.3g} s/m²",
                            "> 0 (shorter l stabilises near the standard value)",
                            "Fig. 4.4(c)", "reproduced" if slope_l > 0 else "NOT reproduced"))
    vc = ", ".join(f"{v:.1f}" for v in crit) or "none"
    comps.append(Comparison("(e) critical speed, fit (2.3) mean level", f"{vc} km/h",
                            "intersection = critical speed (no number printed)",
                            "Fig. 4.4(e)", "computed"))
    md = (f"Maps of {ny} x {nx} points each, vectorised (plant.batch); green stable, red "
          "unstable, black line max Re λ = 0; dotted vertical line the Table 4.1 value. "
          "In (e) the mean friction fit (2.3) is drawn as the path (mu_G(v), dmu/dv(v)) and "
          "its intersection with the border (4.17) gives the critical speed below which "
          "the brake vibrates (at C_rot = 1 and the other Table 4.1 values).\n")
    return SectionResult("Fig. 4.4: stability maps", md, figs, files, comps)


@register_section("fig4_14", "Double-magnet root loci (Fig. 4.14)", 40)
def fig4_14(ctx: ReportContext) -> SectionResult:
    """Root loci of the series and parallel double models over 2 c_x b^2 / c_rot."""
    p = ctx.params
    ratio = np.linspace(0.5, 2.0, ctx.n(76))
    figs, files, comps, loci = [], [], [], {}
    for name in ("double-series", "double-parallel"):
        loc = root_locus(get_model(name, p), p, "cx_ratio", ratio)
        loci[name] = loc
        figs.append(plot_rootlocus(loc, ctx.out / f"fig4_14_{name}.png",
                                   f"Fig. 4.14: {name}, 2 c_x b²/c_rot = 0.5 ... 2",
                                   param_label="stiffness ratio 2 c_x b²/c_rot (-)"))
        cols, header = [ratio], ["cx_ratio"]
        for j in range(loc.tracks.shape[1]):
            cols += [loc.tracks[:, j].real, loc.tracks[:, j].imag]
            header += [f"re_{j}_{loc.patterns[0, j]}", f"im_{j}_{loc.patterns[0, j]}"]
        files.append(write_csv(ctx.out / f"fig4_14_{name}.csv", header, cols))

    def max_re(loc, pattern):
        sel = [j for j in range(loc.tracks.shape[1])
               if loc.patterns[0, j] == pattern and np.any(loc.labels[:, j] != "real")]
        return np.max(loc.tracks[:, sel].real, axis=1)

    s, q = loci["double-series"], loci["double-parallel"]
    d_asym = max_re(s, "asymmetric") - max_re(q, "asymmetric")
    d_sym = np.max(np.abs(max_re(s, "symmetric") - max_re(q, "symmetric")))
    comps.append(Comparison("Re λ4 (asym) series - parallel, over the ratio",
                            f"{d_asym.min():.3f} ... {d_asym.max():.3f} 1/s",
                            "> 0: series raises the asymmetric real parts", "Fig. 4.14(b,d)",
                            "reproduced" if d_asym.min() > 0 else "NOT reproduced"))
    comps.append(Comparison("Re λ2 (sym) series vs parallel", f"max diff {d_sym:.1e} 1/s",
                            "identical", "Fig. 4.14, 4.16(d)",
                            "reproduced" if d_sym < 1e-6 else "NOT reproduced"))
    n_real = int(np.sum(s.labels[0] == "real"))
    md = (f"Both models have {n_real} real eigenvalues and two oscillatory pairs, labelled "
          "from symmetry-adapted coordinates (symmetric (+,+), asymmetric (+,-)); the "
          "tracks are matched by the Hungarian algorithm between successive values. "
          "d_x stays at its default d_rot/(2b²) while c_x varies.\n")
    return SectionResult("Fig. 4.14: double-magnet root loci", md, figs, files, comps)


@register_section("fig4_16", "Double-magnet criteria vs C_rot (Fig. 4.16)", 50)
def fig4_16(ctx: ReportContext) -> SectionResult:
    """Real parts of the symmetric/asymmetric pairs and (4.40)/(4.42) over C_rot."""
    import matplotlib.pyplot as plt

    p = ctx.params
    C = np.linspace(0.5, 3.0, ctx.n(126))
    res = {}
    for name in ("double-series", "double-parallel"):
        ev = evaluate_grid(get_model(name, p), param_grid(p, {"C_rot": C}))
        res[name] = {
            "re_sym": ev.labels.max_real("symmetric"),
            "re_asym": ev.labels.max_real("asymmetric"),
            "criterion": ev.criteria["oscillatory"], "e": ev.coefficients["e"],
        }
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    for name, st in (("double-series", "-"), ("double-parallel", "--")):
        r = res[name]
        axes[0].plot(C, r["e"], st, label=name)
        axes[1].plot(C, r["re_sym"], st, color="tab:blue", label=f"λ2 sym, {name}")
        axes[1].plot(C, r["re_asym"], st, color="tab:red", label=f"λ4 asym, {name}")
        axes[2].plot(C, r["criterion"], st,
                     label=f"{'(4.40)' if 'series' in name else '(4.42)'} {name}")
    panels = (("(c) flux coupling e (4.37)", "e (-)"),
              ("(d) real parts of the oscillatory pairs", "Re λ (1/s)"),
              ("(e) oscillatory criteria (> 0 stable)", "(4.40) / (4.42) (1/s³)"))
    for ax, (t, ylab) in zip(axes, panels):
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xlabel("C_rot (-)")
        ax.set_ylabel(ylab)
        ax.set_title(t)
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    f = save(fig, ctx.out / "fig4_16_double_criteria.png")
    csv = write_csv(ctx.out / "fig4_16.csv",
                    ["C_rot", "re_sym_series", "re_asym_series", "crit_4_40", "e_series",
                     "re_sym_parallel", "re_asym_parallel", "crit_4_42"],
                    [C, res["double-series"]["re_sym"], res["double-series"]["re_asym"],
                     res["double-series"]["criterion"], res["double-series"]["e"],
                     res["double-parallel"]["re_sym"], res["double-parallel"]["re_asym"],
                     res["double-parallel"]["criterion"]])
    ms, mp = get_model("double-series", p), get_model("double-parallel", p)
    b_ser = find_borders(ms, p, "C_rot", 0.5, 3.0, "mode:asymmetric").crossings
    b_ser_sym = find_borders(ms, p, "C_rot", 0.5, 3.0, "mode:symmetric").crossings
    b_par = find_borders(mp, p, "C_rot", 0.5, 3.0, "mode:asymmetric").crossings
    b_osc = find_borders(get_model("single", p), p, "C_rot", 0.5, 3.0,
                         "oscillatory").crossings
    e = float(np.mean(res["double-series"]["e"]))
    vs = b_ser[0] if b_ser else float("nan")
    vp = b_par[0] if b_par else float("nan")
    comps = [
        Comparison("series: asymmetric pair stable above C_rot", f"{vs:.4f}", "2.38",
                   "Fig. 4.16(d)", _pct(vs, 2.38)),
        Comparison("parallel: both pairs stable above C_rot", f"{vp:.4f}", "1.66 (= 1.64)",
                   "Fig. 4.16(d)", f"{_pct(vp, 1.64)} vs 1.64; equals (4.17) border "
                   f"{b_osc[0] if b_osc else float('nan'):.4f}"),
        Comparison("series: symmetric pair border", f"{b_ser_sym[0] if b_ser_sym else 0:.4f}",
                   "identical to parallel", "Fig. 4.16(d)",
                   "reproduced" if b_ser_sym and abs(b_ser_sym[0] - vp) < 1e-6
                   else "NOT reproduced"),
        Comparison("coupling e", f"{e:.4f}", "N²/(2 G R_el) = 1.5, constant", "(4.37)",
                   "reproduced" if abs(e - 1.5) < 1e-9 else "NOT reproduced"),
    ]
    md = ("With 2 c_x b²/c_rot = 1 the parallel model is two copies of the single magnet "
          "(its symmetric and asymmetric pairs coincide; the labels come from the "
          "symmetry blocks, the borders from max Re λ of each labelled pair). The thesis' "
          "1.66 for the parallel model and 1.64 for (4.17) must be equal under this "
          "assumption; the model gives the same value for both.\n")
    return SectionResult("Fig. 4.16: double-magnet criteria vs C_rot", md, [f], [csv], comps)
