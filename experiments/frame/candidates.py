"""Physical candidates for the unreproduced chapter-5/6 findings: eigen-analysis table.

Each candidate is one physical change of the ``four-magnet`` model (a parameter, a
:class:`plant.frame.model.FrameOptions` field or a frame preset), with its argument from
the thesis in docs/frame.md ("Physical candidates"). For each, along the mean-μ speed
sweep (72 → 3 km/h, e_z = 0.47 mm, continuation from the top speed) of the original,
Design 2 and Design 3:

- the four unreproduced findings: f(asym1) at 20 km/h (thesis: the 1st asymmetric mode
  at 8 Hz belongs to the shaker, 2.3), Re(sym1) below 35 km/h (thesis: > 0 below
  35 km/h, maximum below 8 km/h), and — from braking runs, not here — onset and
  low-speed amplitudes;
- what is reproduced today: the asym2 window (unstable ≈ 65 → 6.6 km/h, thesis 70 / 10,
  peak ≈ 12 km/h, thesis 20), D2 stable everywhere, D3 asym2 stable with sym1 unchanged
  (exact), f(sym1) / f(asym2) ≈ 18 / 28 Hz.

Run from the repository root (≈ 15 s CPU per candidate)::

    python -m experiments.frame.candidates [--only NAME,...] [--json out.json]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from plant.atomic_io import atomic_write_json
from plant.errors import SteadyStateError
from plant.frame.model import frame_model
from plant.frame.sweeps import speed_sweep
from plant.presets import preset
from plant.units import kmh_to_ms

#: Speed grid (km/h), decreasing, as in a braking run.
SPEEDS_KMH = (72, 65, 60, 50, 40, 35, 30, 25, 20, 15, 12, 10, 8, 6.6, 5, 3)
DESIGNS = ("original", "d2", "d3")


@dataclass(frozen=True)
class Candidate:
    """One physical variant of the model.

    Attributes
    ----------
    name : str
        Short name (table key).
    argument : str
        One-line physical argument (thesis section).
    params : dict
        BrakeParams overrides of preset ``thesis-ch5-frame``.
    options : dict
        FrameOptions fields.
    """

    name: str
    argument: str
    params: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)


CANDIDATES: tuple[Candidate, ...] = (
    Candidate("baseline", "preset thesis-ch5-frame (rigid magnets, Coulomb along v_rel)"),
    Candidate("kappa-0.5", "anisotropic lateral friction mu_y = 0.5 mu_x (3.7; contact "
              "conditions poorly known, 5.3)", params={"kappa": 0.5}),
    Candidate("kappa-0.25", "anisotropic lateral friction mu_y = 0.25 mu_x",
              params={"kappa": 0.25}),
    Candidate("brush-1mm", "pre-sliding (brush) lateral friction, relaxation length 1 mm",
              options={"lateral_relaxation_m": 1e-3}),
    Candidate("brush-1cm", "pre-sliding (brush) lateral friction, relaxation length 1 cm "
              "(beyond a steel pole shoe's shear compliance)",
              options={"lateral_relaxation_m": 1e-2}),
    Candidate("stop-2e7", "compliant stop bracket / bogie attachment, 2e7 N/m (3.1.2: "
              "stops are spring-damper elements; stiffness not given)",
              params={"k_stop": 2e7}),
    Candidate("stop-1e7", "compliant stop bracket / bogie attachment, 1e7 N/m",
              params={"k_stop": 1e7}),
    Candidate("stop-damp-0", "undamped stop contact (c_stop = 0)", params={"c_stop": 0.0}),
    Candidate("segmented-0.1", "segmented magnet body (3.1.2, Fig. 3.3: endpieces and "
              "intermediate elements in a coil body), bending stiffness 0.1 of solid steel",
              options={"preset": "thesis-ch5-segmented-0.1"}),
    Candidate("segmented-0.03", "segmented magnet body, 0.03 of solid steel",
              options={"preset": "thesis-ch5-segmented-0.03"}),
    Candidate("segmented-0.03-weld-2e8", "segmented magnet body (0.03 of solid steel) with "
              "the welding as stiff as the endpiece contacts (k_weld = k_contact = 2e8; the "
              "calibrated 6.5e7 stood for the magnet's own compliance, plant/frame/NOTES.md)",
              params={"k_weld": 2e8}, options={"preset": "thesis-ch5-segmented-0.03"}),
    Candidate("segmented-0.03-weld-1e8", "segmented magnet body (0.03), k_weld = 1e8",
              params={"k_weld": 1e8}, options={"preset": "thesis-ch5-segmented-0.03"}),
    Candidate("segmented-0.1-weld-2e8", "segmented magnet body (0.1), k_weld = 2e8",
              params={"k_weld": 2e8}, options={"preset": "thesis-ch5-segmented-0.1"}),
    Candidate("mu-high", "friction level high mu_G (Fig. 2.16; 5.3 ALT mu_G oscillates "
              "between low and high)", params={"mu_level": "high"}),
    Candidate("mu-low", "friction level low mu_G", params={"mu_level": "low"}),
)


def _first(modes, label):
    return next((m for m in modes if m.label == label), None)


def _crossings(v, re):
    """Speeds (km/h) where ``re`` changes sign along the grid (linear interpolation)."""
    out = []
    for k in range(len(v) - 1):
        a, b = re[k], re[k + 1]
        if np.isfinite(a) and np.isfinite(b) and (a > 0) != (b > 0):
            out.append(float(v[k] + (v[k + 1] - v[k]) * a / (a - b)))
    return out


def evaluate(c: Candidate, designs: tuple[str, ...] = DESIGNS) -> dict:
    """Speed sweeps of the original (and D2, D3 if in ``designs``); summary row."""
    p = preset("thesis-ch5-frame").replace(**c.params)
    v = np.array(SPEEDS_KMH, float)
    sweeps = {}
    for d in designs:
        m = frame_model(d, p, **c.options)
        try:
            sweeps[d] = speed_sweep(m, p, kmh_to_ms(v))
        except SteadyStateError as exc:
            return {"name": c.name, "error": f"{d}: {exc}"}

    def series(d, label, what="re"):
        if d not in sweeps:
            return np.full(v.size, np.nan)
        return np.array([getattr(_first(r["modes"], label), what, np.nan)
                         if _first(r["modes"], label) else np.nan for r in sweeps[d]])

    k20 = int(np.argmin(np.abs(v - 20)))
    a2 = series("original", "asym2")
    s1 = series("original", "sym1")
    low = v < 35
    d2max = np.array([max((m.re for m in r["modes"] if m.freq_hz < 60), default=np.nan)
                      for r in sweeps["d2"]]) if "d2" in sweeps else np.full(v.size, np.nan)
    s1_d3 = series("d3", "sym1")
    row = {
        "name": c.name,
        "f_asym1_20": float(series("original", "asym1", "freq_hz")[k20]),
        "f_sym1_20": float(series("original", "sym1", "freq_hz")[k20]),
        "f_asym2_20": float(series("original", "asym2", "freq_hz")[k20]),
        "sym1_max_re_below35": float(np.nanmax(s1[low])),
        "sym1_at_kmh": float(v[low][np.nanargmax(s1[low])]),
        "sym1_unstable_kmh": [float(x) for x in v[(s1 > 0)]],
        "asym2_crossings_kmh": _crossings(v, a2),
        "asym2_peak_re": float(np.nanmax(a2)),
        "asym2_peak_kmh": float(v[np.nanargmax(a2)]),
        "d2_max_re": float(np.nanmax(d2max)) if np.any(np.isfinite(d2max)) else np.nan,
        "d3_asym2_max_re": float(np.nanmax(series("d3", "asym2")))
        if "d3" in sweeps else np.nan,
        "d3_sym1_dev_20": float(abs(s1_d3[k20] - s1[k20])),
        "closed_per_side": [int(sum(1 for k, cc in r["contacts"].items()
                                    if cc["closed"] and k[0] in "AB"))
                            for r in sweeps["original"]],
    }
    return row


def main(argv: list[str] | None = None) -> None:
    """Evaluate the candidates and print the table."""
    ap = argparse.ArgumentParser(description="frame physics candidates (eigen-analysis)")
    ap.add_argument("--only", default=None, help="comma-separated candidate names")
    ap.add_argument("--designs", default=",".join(DESIGNS),
                    help="designs to sweep (original always first; d2, d3 optional)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    designs = tuple(args.designs.split(","))
    names = None if args.only is None else set(args.only.split(","))
    rows = []
    for c in CANDIDATES:
        if names is not None and c.name not in names:
            continue
        t0 = time.process_time()
        r = evaluate(c, designs)
        r["cpu_s"] = time.process_time() - t0
        rows.append(r)
        if "error" in r:
            print(f"{c.name}: {r['error']}", flush=True)
            continue
        cr = "/".join(f"{x:.1f}" for x in r["asym2_crossings_kmh"]) or "none"
        print(f"{c.name:15} asym1 {r['f_asym1_20']:5.1f} sym1 {r['f_sym1_20']:5.1f} asym2 "
              f"{r['f_asym2_20']:5.1f} Hz | sym1 maxRe<35 {r['sym1_max_re_below35']:+.2f} at "
              f"{r['sym1_at_kmh']:g} | asym2 0-cross {cr} peak {r['asym2_peak_re']:+.2f} at "
              f"{r['asym2_peak_kmh']:g} | D2 max {r['d2_max_re']:+.2f} | D3 asym2 "
              f"{r['d3_asym2_max_re']:+.2f} sym1 dev {r['d3_sym1_dev_20']:.1e} | "
              f"closed {r['closed_per_side']} ({r['cpu_s']:.0f} s)", flush=True)
    if args.json is not None:
        atomic_write_json(args.json, {"speeds_kmh": list(SPEEDS_KMH), "rows": rows})


if __name__ == "__main__":
    main()
