"""Report section: the four-magnet flexible frame model against thesis chapters 5-6.

Designs original, d1, d2, d3 of the ``four-magnet`` model (plant/frame/, preset
``thesis-ch5-frame``: Tables 5.1/5.3, mean mu fit, e_z = 0.47 mm, kappa = 1) on a small
speed grid (72 -> 3 km/h, 14 speeds at resolution 1): the labelled braking-state modes
at 20 km/h beside the 8/18/28 Hz targets, Re(lambda) of asym2 and sym1 against speed
(Fig. 5.3, Figs. 6.5-6.9), the speeds where asym2 crosses zero, the contact status over
the sliding friction coefficient at e_z = 0.47 mm (linear law, Table 5.2 / Fig. 5.1) and
the brake and normal forces per design at 20 and 10 km/h (Figs. 6.3/6.4), and a short
nonlinear run of the original design and Design 2 at a constant 20 km/h (2 s at
resolution 1, ~13 s of CPU; shorter below) for the stop-force vibration of Figs. 5.6/6.10.
The full 43.2 km/h braking manoeuvre (37 s per run) is
``python -m experiments.frame.braking_run``. The section uses
its own preset; the report's ``--preset`` (chapter 4) does not apply. The full studies:
``python -m experiments.frame.design_sweep`` and ``mtbctl designs --map``.
"""

from __future__ import annotations

import itertools
import json
from importlib import resources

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
from plant.frame.assembly import assemble_frame
from plant.frame.linear_modes import mode_by_label
from plant.frame.manoeuvre import braking_manoeuvre
from plant.frame.model import frame_model
from plant.frame.presets import PRESETS as FRAME_PRESETS
from plant.frame.shaker import shaker_frequencies
from plant.frame.sweeps import contact_sweep, speed_sweep
from plant.presets import preset
from plant.units import kmh_to_ms

__all__ = ["DESIGNS", "FORCE_SPEEDS_KMH", "SPEEDS_KMH", "constant_speed_runs", "crossings",
           "frame_designs", "speed_grid"]

DESIGNS = ("original", "d1", "d2", "d3")
SPEEDS_KMH = (72.0, 60.0, 50.0, 40.0, 30.0, 25.0, 20.0, 15.0, 12.0, 10.0, 8.0, 6.0, 4.0, 3.0)
"""Speed grid at resolution 1 (km/h, decreasing: each steady state warm-starts the next)."""
FORCE_SPEEDS_KMH = (20.0, 10.0)
"""Speeds of the brake/normal-force comparison (always in the grid; km/h)."""
MU_G = (0.08, 0.12, 0.16, 0.20, 0.24, 0.28, 0.32)
"""Sliding friction coefficients of the contact-status sweep (Table 5.2 range)."""
E_Z_CONTACT = 0.47e-3
"""Pick-up-welding height of the contact sweep (m, Table 5.3)."""
LABELS = ("lateral", "asym1", "sym1", "asym2")
TARGET_HZ = {"asym1": 8.0, "sym1": 18.0, "asym2": 28.0}
"""Braking-state frequency targets (Hz, thesis ch. 2.3 / docs/model_notes.md)."""


ENSEMBLE_FILE = "frame_onset_ensemble.json"
"""Stored seed-ensemble result (package data of mtbctl.report, written by
``python -m experiments.frame.onset_ensemble --json``): 8 braking runs cost minutes, too
long for the report, so the report shows the stored statistics and says so."""


def _ensemble_rows() -> list[Comparison]:
    """Onset and low-speed amplitude rows from the stored seed ensemble."""
    try:
        doc = json.loads(resources.files("mtbctl.report").joinpath(ENSEMBLE_FILE)
                         .read_text("utf-8"))
    except (FileNotFoundError, ValueError):
        note = "not available (run python -m experiments.frame.onset_ensemble)"
        return [Comparison("frame braking run: onset speed over a seed ensemble (km/h)",
                           note, "≈ 20", "ch. 5.3, Fig. 5.5", "not run")]
    st, n = doc["stats"], doc["n_done"]
    on, rat = st["onset_kmh"], st["env_ratio_lt10"]
    method = f"{doc['method']}, " if doc.get("method") else ""
    src = (f"stored ensemble, {n} of {doc.get('n_requested', n)} seeds, {method}"
           f"{doc.get('commit', 'unknown commit')}")
    onset_ok = on["n"] > 0 and abs(on["median"] - 20) <= 5
    return [
        Comparison("frame braking run: onset speed, median [min, max] over seeds (km/h)",
                   f"{on['median']:.1f} [{on['min']:.1f}, {on['max']:.1f}] ({src})",
                   "≈ 20 (t ≈ 4 s)", "ch. 5.3, Fig. 5.5",
                   "reproduced (median within ±5 km/h)" if onset_ok else
                   "NOT reproduced: the linear asym2 mode is unstable from ≈ 65 km/h, so "
                   "the onset is a growth time from the seed; no candidate changes that "
                   "(docs/frame.md, Physical candidates)"),
        Comparison("frame braking run: envelope below 10 km/h / 15-25 km/h, median "
                   "[min, max]",
                   f"{rat['median']:.2f} [{rat['min']:.2f}, {rat['max']:.2f}] ({src})",
                   "< 1 (smaller amplitudes below 10 km/h)", "ch. 5.3, Fig. 5.5",
                   "reproduced" if rat["n"] > 0 and rat["max"] < 1 else
                   "partly (smaller in some seeds)" if rat["n"] > 0 and rat["min"] < 1 else
                   "NOT reproduced: the impacting limit cycle persists below the linear "
                   "recovery (docs/frame.md, Physical candidates)"),
    ]


def speed_grid(resolution: float) -> np.ndarray:
    """Speeds (km/h) for ``resolution``: all of :data:`SPEEDS_KMH` at 1, fewer below.

    The force speeds, 12 km/h (the asym2 peak at resolution 1) and the grid ends are
    always kept; at least 7 speeds.
    """
    full = np.array(SPEEDS_KMH)
    n = max(7, min(len(full), round(len(full) * resolution)))
    idx = set(np.round(np.linspace(0, len(full) - 1, n)).astype(int).tolist())
    idx |= {int(np.flatnonzero(full == v)[0]) for v in (*FORCE_SPEEDS_KMH, 12.0)}
    return full[sorted(idx)]


def crossings(speeds: np.ndarray, re: np.ndarray) -> list[float]:
    """Speeds (km/h) where ``re`` changes sign, by linear interpolation (NaN skipped)."""
    out = []
    for k in range(len(speeds) - 1):
        a, b = re[k], re[k + 1]
        if np.isfinite(a) and np.isfinite(b) and (a > 0) != (b > 0):
            out.append(float(speeds[k] + (speeds[k + 1] - speeds[k]) * a / (a - b)))
    return out


RUN_KMH = 20.0
"""Speed of the short nonlinear runs (km/h; inside the original design's asym2 window)."""


def constant_speed_runs(base, t_end: float, designs=("original", "d2")) -> dict:
    """Nonlinear runs at a constant :data:`RUN_KMH` from the steady state nudged by 0.1 mm
    along asym2 (:func:`plant.frame.manoeuvre.braking_manoeuvre` with a standstill time
    far beyond ``t_end``: the speed falls by < 1e-5 of itself).

    Returns
    -------
    dict
        Design -> ``t`` (s), ``F_B_A``, ``F_B_C`` (N), ``summary`` (ManoeuvreSummary),
        ``pp_end`` (peak-to-peak F_B_A over the last quarter, N).
    """
    out = {}
    for d in designs:
        res, summ = braking_manoeuvre(frame_model(d, base), base, v0_kmh=RUN_KMH,
                                      t_stop=1e6, t_end=t_end)
        late = res.t >= 0.75 * t_end
        out[d] = {"t": res.t, "F_B_A": res["F_B_A"], "F_B_C": res["F_B_C"], "summary": summ,
                  "pp_end": float(np.ptp(res["F_B_A"][late]))}
    return out


def _re(rows: list[dict], label: str) -> np.ndarray:
    out = []
    for r in rows:
        m = mode_by_label(r["modes"], label)
        out.append(m.re if m is not None else np.nan)
    return np.array(out)


def _max_re(rows: list[dict]) -> np.ndarray:
    """Largest Re(lambda) of the modes below 60 Hz (labelled and real) per speed."""
    return np.array([max(m.re for m in r["modes"] if m.label != "other") for r in rows])


def _window(speeds, re) -> tuple[float, float]:
    """(upper, lower) edge of the unstable speed window of ``re`` (NaN if none)."""
    if not np.any(re > 0):
        return float("nan"), float("nan")
    cr = crossings(speeds, re)
    hi = max(cr) if cr and re[0] <= 0 else float(speeds[0])
    lo = min(cr) if cr and re[-1] <= 0 else float(speeds[-1])
    return hi, lo


def _f(x: float, fmt: str = ".1f") -> str:
    return "–" if not np.isfinite(x) else format(x, fmt)


@register_section("frame", "Four-magnet flexible frame model: modes, contacts and designs "
                  "(ch. 5-6, Table 5.2, Figs. 5.3, 6.3-6.9)", 70)
def frame_designs(ctx: ReportContext) -> SectionResult:
    """Modes, stability vs speed, contacts and forces of the frame designs."""
    base = preset("thesis-ch5-frame")
    speeds = speed_grid(ctx.resolution)
    sweeps = {d: speed_sweep(frame_model(d, base), base, kmh_to_ms(speeds)) for d in DESIGNS}
    re_a2 = {d: _re(sweeps[d], "asym2") for d in DESIGNS}
    re_s1 = {d: _re(sweeps[d], "sym1") for d in DESIGNS}
    max_re = {d: _max_re(sweeps[d]) for d in DESIGNS}
    fb = {d: np.array([r["outputs"]["F_B"] for r in sweeps[d]]) for d in DESIGNS}
    fn = {d: np.array([r["outputs"]["F_N_total"] for r in sweeps[d]]) for d in DESIGNS}
    k20 = int(np.flatnonzero(speeds == 20.0)[0])
    kf = [int(np.flatnonzero(speeds == v)[0]) for v in FORCE_SPEEDS_KMH]

    # contact status over mu_G (linear law, from rest at the first mu_G), original design
    lin = base.replace(friction_law="linear")
    csw = contact_sweep(frame_model("original", lin), lin, MU_G, [E_Z_CONTACT])
    n_closed = [r["n_closed_left"] for r in csw]

    t_run = 2.0 if ctx.resolution >= 1.0 else max(0.4, 2.0 * ctx.resolution)
    runs = constant_speed_runs(base, t_run)

    # figure: Re asym2 (d2: asym2 unlabelled above 4 km/h, its largest Re) and Re sym1 vs
    # speed, on a dense grid (>= 40 speeds at resolution 1; the table keeps its speeds)
    dense = np.linspace(SPEEDS_KMH[0], SPEEDS_KMH[-1], max(12, ctx.n(42, 12)))
    dsw = {d: speed_sweep(frame_model(d, base), base, kmh_to_ms(dense)) for d in DESIGNS}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    for d in DESIGNS:
        ra2 = _re(dsw[d], "asym2")
        y = ra2 if np.all(np.isfinite(ra2)) else _max_re(dsw[d])
        axes[0].plot(dense, y, "-", lw=1.2,
                     label=d if np.all(np.isfinite(ra2)) else f"{d} (max Re, all modes)")
        axes[1].plot(dense, _re(dsw[d], "sym1"), lw=1.2, label=d,
                     ls="--" if d == "d3" else "-")
    for ax, title in zip(axes, ("asym2 (28 Hz frame mode)", "sym1 (18 Hz symmetric mode)"),
                         strict=True):
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel("speed (km/h)")
        ax.set_ylabel("Re(lambda) (1/s)")
        ax.set_title(f"{title}, mean mu, e_z = 0.47 mm")
        ax.set_ylim(-8, 5)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    png = atomic_savefig(fig, ctx.out / "frame_re_vs_speed.png", dpi=110)
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.6), sharey=True)
    for ax, (d, r) in zip(axes, runs.items(), strict=True):
        ax.plot(r["t"], r["F_B_A"] / 1e3, lw=0.7, label="stop A (left)")
        ax.plot(r["t"], r["F_B_C"] / 1e3, lw=0.7, label="stop C (right)")
        ax.set_title(f"{d}, constant {RUN_KMH:g} km/h")
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[0].set_ylabel("stop force F_B (kN)")
    fig.tight_layout()
    png_run = atomic_savefig(fig, ctx.out / "frame_stop_forces.png", dpi=110)
    plt.close(fig)
    header, cols = ["speed_kmh"], [speeds]
    for d in DESIGNS:
        header += [f"re_asym2_{d}", f"re_sym1_{d}", f"max_re_{d}", f"F_B_{d}", f"F_N_{d}"]
        cols += [re_a2[d], re_s1[d], max_re[d], fb[d], fn[d]]
    csv = write_csv(ctx.out / "frame_designs.csv", header, cols)
    csv_c = write_csv(ctx.out / "frame_contacts.csv", ["mu_G", "n_closed_left", "closed"],
                      [[r["mu_G"] for r in csw], n_closed,
                       [" ".join(r["closed"]) for r in csw]])

    # tables
    freqs = {}
    rows = ["| design | " + " | ".join(f"{lab} (Hz)" for lab in LABELS) + " |",
            "|---" * (len(LABELS) + 1) + "|",
            "| target | – | 8 | 18 | 28 |"]
    for d in DESIGNS:
        ms = sweeps[d][k20]["modes"]
        freqs[d] = {lab: (m.freq_hz if (m := mode_by_label(ms, lab)) else np.nan)
                    for lab in LABELS}
        rows.append(f"| {d} | " + " | ".join(_f(freqs[d][lab]) for lab in LABELS) + " |")
    md = ("Preset thesis-ch5-frame (mean mu fit, e_z = 0.47 mm, kappa = 1, 72 states). "
          "Labelled braking-state modes at 20 km/h:\n\n" + "\n".join(rows) + "\n\n")
    win = {d: _window(speeds, re_a2[d] if np.all(np.isfinite(re_a2[d])) else max_re[d])
           for d in DESIGNS}
    rows = ["| design | asym2 zero crossings (km/h) | unstable window (km/h) | "
            "max Re asym2 (1/s) | max Re sym1 (1/s) | max Re all modes (1/s) |",
            "|---|---|---|---|---|---|"]
    for d in DESIGNS:
        cr = ", ".join(f"{c:.1f}" for c in crossings(speeds, re_a2[d])) or "none"
        w = "stable" if not np.isfinite(win[d][0]) else f"{win[d][1]:.1f}-{win[d][0]:.1f}"
        rows.append(f"| {d} | {cr} | {w} | {_f(np.nanmax(re_a2[d]), '+.2f')} | "
                    f"{_f(np.nanmax(re_s1[d]), '+.2f')} | {np.max(max_re[d]):+.2f} |")
    md += (f"Stability along the speed ({speeds[0]:g} -> {speeds[-1]:g} km/h, "
           f"{len(speeds)} speeds; a design without an asym2-labelled mode at some speeds, "
           "d2 above 4 km/h, is plotted and windowed by the largest Re of all modes):\n\n"
           + "\n".join(rows) + "\n\n")
    if np.max(max_re["d3"]) > 0:
        md += (f"d3 removes the asym2 instability but keeps a weakly unstable low-speed mode "
               f"(max Re {np.max(max_re['d3']):+.2f} 1/s, at "
               f"{speeds[int(np.argmax(max_re['d3']))]:g} km/h; plant/frame/NOTES.md).\n\n")
    rows = ["| design | " + " | ".join(f"F_B {v:g} km/h (kN) | F_N {v:g} km/h (kN)"
                                       for v in FORCE_SPEEDS_KMH) + " | F_B / original |",
            "|---" * (2 * len(kf) + 2) + "|"]
    for d in DESIGNS:
        rows.append(f"| {d} | " + " | ".join(f"{fb[d][k] / 1e3:.1f} | {fn[d][k] / 1e3:.1f}"
                                           for k in kf) + " | "
                    + " / ".join(f"{fb[d][k] / fb['original'][k]:.3f}" for k in kf) + " |")
    md += ("Brake and normal force in the steady braking state (Figs. 6.3/6.4):\n\n"
           + "\n".join(rows) + "\n\n")
    md += ("Contact status, original design, e_z = 0.47 mm, linear friction law (from rest, "
           "mu_G rising): closed contacts on the left side (of 6) per mu_G: "
           + ", ".join(f"{m:.2f}: {n}" for m, n in zip(MU_G, n_closed, strict=True))
           + ".\n\n")
    ro, r2 = runs["original"]["summary"], runs["d2"]["summary"]
    md += (f"Nonlinear runs at a constant {RUN_KMH:g} km/h, {t_run:g} s from the steady state "
           "nudged 0.1 mm along asym2 (CVODES BDF): original: F_B,A peak-to-peak "
           f"{runs['original']['pp_end'] / 1e3:.1f} kN over the last quarter, "
           f"{ro.stop_contact_losses['A']} / {ro.stop_contact_losses['C']} stop-contact "
           f"losses at A / C, left/right correlation {ro.lr_correlation:+.2f}; Design 2: "
           f"{runs['d2']['pp_end']:.3g} N peak-to-peak, {r2.stop_contact_losses['A']} / "
           f"{r2.stop_contact_losses['C']} losses. The full 43.2 km/h braking manoeuvre "
           "(37 s per run on 2 cores): `python -m experiments.frame.braking_run "
           "original,d2`.\n")

    # comparisons
    hi, lo = win["original"]
    j = int(np.nanargmax(re_a2["original"]))
    pk, pk_re = float(speeds[j]), float(re_a2["original"][j])
    ok = [abs(hi - 70) <= 10, abs(lo - 10) <= 5, abs(pk - 20) <= 5]
    verdict = ("reproduced" if all(ok) else "NOT reproduced" if not any(ok) else
               "partly: " + ", ".join(n for n, o in zip(("onset", "recovery", "peak"), ok,
                                                        strict=True) if o)
               + " reproduced; " + ", ".join(n for n, o in zip(("onset", "recovery", "peak"),
                                                             ok, strict=True) if not o)
               + " off")
    d2_max = float(np.max(max_re["d2"]))
    d2_rel = [fb["d2"][k] / fb["original"][k] for k in kf]
    d3_a2 = float(np.nanmax(re_a2["d3"]))
    sym_same = bool(np.allclose(re_s1["d3"], re_s1["original"], rtol=1e-6, atol=1e-9,
                                equal_nan=True))
    width = {d: (win[d][0] - win[d][1]) if np.isfinite(win[d][0]) else 0.0 for d in DESIGNS}
    d1_smaller = width["d1"] < width["original"]
    d1_verdict = ("NOT reproduced" if not d1_smaller else
                  "reproduced" if win["d1"][1] >= win["original"][1] else
                  "partly: the onset moves down, but the window reaches lower speeds")
    opened = next((m for m, n in zip(MU_G, n_closed, strict=True) if 0 <= n < 6), np.nan)
    mono = all(a >= b for a, b in itertools.pairwise(n_closed))
    c_verdict = ("reproduced (qualitatively)" if n_closed[0] == 6 and n_closed[-1] < 6 and mono
                 and 0.12 <= opened <= 0.24 else "NOT reproduced")
    f1 = freqs["original"]["asym1"]
    fp = FRAME_PRESETS["thesis-ch5"]
    shaker = shaker_frequencies(assemble_frame(fp.geometry, fp.sections))
    sym_low = float(np.nanmax(re_s1["original"][speeds < 35]))
    in_band = all(abs(freqs["original"][lab] - TARGET_HZ[lab]) <= 0.1 * TARGET_HZ[lab]
                  for lab in ("sym1", "asym2"))
    run_ok = (runs["original"]["pp_end"] > 100 * max(runs["d2"]["pp_end"], 1.0)
              and ro.lr_correlation < 0)
    comps = [
        Comparison("frame: 28 Hz mode (asym2) unstable window, original (km/h)",
                   f"{_f(lo)}-{_f(hi)}, peak at {pk:g} ({pk_re:+.2f} 1/s)",
                   "< 70, peak ≈ 20, stable < 10", "Fig. 5.3", verdict),
        Comparison("frame: sym1 / asym2 at 20 km/h (Hz)",
                   f"{freqs['original']['sym1']:.1f} / {freqs['original']['asym2']:.1f}",
                   "18 / 28", "ch. 6.2 (braking state: f(λ3), f(λ4))",
                   "reproduced (±10 %)" if in_band else "NOT reproduced"),
        Comparison("frame: asymmetric modes in the thesis' shaker case (magnets off, "
                   "stops fixed x+y), 8 Hz / 28 Hz type (Hz); asym1 braking, 20 km/h",
                   f"{shaker['asym_8hz_type']:.2f} / {shaker['asym_28hz_type']:.1f}; "
                   f"{f1:.1f}",
                   "8 / 28 (shaker); braking asym1 not stated", "ch. 2.3, Fig. 2.15",
                   "reproduced (±10 %)" if abs(shaker["asym_8hz_type"] - 8) <= 0.8 and
                   abs(shaker["asym_28hz_type"] - 28) <= 2.8 else
                   "NOT reproduced: no physical track-rod section gives both (rod stiff "
                   "enough for 8 Hz puts the 28 Hz type at ≈ 38 Hz and the braking asym2 "
                   "above 40 Hz); no candidate changes it (docs/frame.md, Physical "
                   "candidates)"),
        Comparison("frame D2: max Re(lambda), all modes (1/s); F_B / original at "
                   + " / ".join(f"{v:g}" for v in FORCE_SPEEDS_KMH) + " km/h",
                   f"{d2_max:+.2f}; " + " / ".join(f"{r:.3f}" for r in d2_rel),
                   "stable everywhere, higher brake force", "Figs. 6.3-6.5",
                   "reproduced" if d2_max < 0 and min(d2_rel) > 1 else "NOT reproduced"),
        Comparison("frame D3: max Re asym2 (1/s); sym1 unchanged",
                   f"{d3_a2:+.2f}; {sym_same}", "stable; unchanged", "Fig. 6.9",
                   "reproduced" if d3_a2 < 0 and sym_same else
                   "partly" if d3_a2 < 0 or sym_same else "NOT reproduced"),
        Comparison("frame D1: asym2 unstable window (km/h)",
                   f"{_f(win['d1'][1])}-{_f(win['d1'][0])} vs {_f(lo)}-{_f(hi)}",
                   "smaller than original", "Fig. 6.5(b)", d1_verdict),
        Comparison("frame: closed contacts per side vs mu_G, e_z = 0.47 mm",
                   " ".join(str(n) for n in n_closed) + f" (first opening at {opened:g})",
                   "6 -> 5 -> 4, transition mu_G ≈ 0.16-0.22", "Table 5.2, Fig. 5.1",
                   c_verdict),
        Comparison(f"frame, nonlinear {RUN_KMH:g} km/h: F_B,A peak-to-peak original / D2 (kN); "
                   "left/right correlation; stop-contact losses A (original)",
                   f"{runs['original']['pp_end'] / 1e3:.1f} / {runs['d2']['pp_end'] / 1e3:.2g}; "
                   f"{ro.lr_correlation:+.2f}; {ro.stop_contact_losses['A']}",
                   "original: asymmetric stop-force vibration with contact loss; D2: none",
                   "Figs. 5.6, 6.10",
                   ("reproduced" if ro.stop_contact_losses["A"] > 0 else
                    "partly (vibration grows, no stop-contact loss yet in this short run)")
                   if run_ok else "NOT reproduced"),
        Comparison("frame: sym1 unstable at low speed, max Re below 35 km/h (1/s)",
                   f"{sym_low:+.2f}", "> 0 (unstable below 35 km/h)", "Fig. 5.3",
                   "reproduced" if sym_low > 0 else
                   "NOT reproduced in sym1 (the low-speed symmetric instability appears in "
                   "sym2, 31 Hz); candidates that move it into sym1 (stop compliance) "
                   "break the asym2 onset (docs/frame.md, Physical candidates)"),
        *_ensemble_rows(),
    ]
    return SectionResult(
        "Four-magnet flexible frame model: modes, contacts and designs", md, [png, png_run],
        [csv, csv_c], comps,
    )
