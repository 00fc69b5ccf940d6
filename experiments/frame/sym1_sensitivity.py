"""Sensitivity of Re(sym1) and Re(asym2) to the assumed (not-from-the-thesis) parameters.

Thesis 5.2 (Fig. 5.3): Re(λ3) (1st symmetric mode, ~18 Hz) > 0 below 35 km/h with its
maximum below 8 km/h, where Re(λ3) > Re(λ4). Our frame model keeps sym1 stable. This
study varies one assumed parameter at a time around the preset ``thesis-ch5-frame``
(original design, mean μ, e_z = 0.47 mm) and prints Re(sym1) and Re(asym2) at 30, 15, 8
and 5 km/h, plus the largest Re of any other mode below 60 Hz.

Run ``python -m experiments.frame.sym1_sensitivity [--only NAME,...]`` from the
repository root (about 1-2 min on one core).
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from plant.designs import design_by_name
from plant.errors import SteadyStateError
from plant.frame.linear_modes import frame_modes, mode_by_label
from plant.frame.model import FrameOptions, build_frame_model
from plant.frame.presets import PRESETS as FRAME_PRESETS
from plant.frame.steady import frame_steady_state
from plant.presets import preset
from plant.units import kmh_to_ms

SPEEDS_KMH = (30.0, 15.0, 8.0, 5.0)

#: Parameter -> values tried (SI); the first entry of each list is the preset value.
PARAM_VALUES: dict[str, tuple[float, ...]] = {
    "k_stop": (5e7, 1e7, 2e8),
    "c_stop": (0.5, 0.0, 2.0),
    "k_contact": (2e8, 5e7, 1e9),
    "c_contact": (0.5, 0.05, 2.0),
    "k_weld": (6.5e7, 5e7, 8e7),
    "w_contact": (2e-6, 0.5e-6, 8e-6),
    "D": (0.01, 0.005, 0.02),
    "e_z": (0.47e-3, 0.3e-3, 0.6e-3),
    "kappa": (1.0, 0.5, 0.25),
}
#: Structural options (model rebuilt): FrameOptions fields and geometry fields.
OPTION_VALUES: dict[str, tuple[float, ...]] = {"hf_damping": (0.3, 0.0, 0.6)}
GEOMETRY_VALUES: dict[str, tuple[float, ...]] = {"magnet_mass": (80.0, 50.0, 120.0)}


def _model(options: FrameOptions):
    return build_frame_model(design_by_name("original"), options)


def _row(model, params, base_states=None):
    """Re(sym1), Re(asym2), max Re of the others, f(sym1) per speed; continuation along v."""
    out, x, prev = [], None, None
    for k, vk in enumerate(SPEEDS_KMH):
        pv = params.replace(v=kmh_to_ms(vk))
        x0 = x if base_states is None else base_states[k][0]
        path = () if base_states is None else (base_states[k][1],)
        if prev is not None and base_states is None:
            path = (prev,)
        try:
            op = frame_steady_state(model, pv, x0=x0, path=path)
        except SteadyStateError:
            out.append(None)
            continue
        x, prev = op.x, pv
        modes = frame_modes(model, op)
        s1, a2 = mode_by_label(modes, "sym1"), mode_by_label(modes, "asym2")
        s2 = mode_by_label(modes, "sym2")
        others = [m.re for m in modes if m.label not in ("sym1", "sym2", "asym2", "other")
                  and m.freq_hz < 60]
        n_closed = sum(op.outputs[f"closed_{c}"] > 0.5 for c in ("A1", "A2", "AZG", "B1",
                                                                 "B2", "BZG"))
        out.append({"sym1": s1.re if s1 else np.nan, "asym2": a2.re if a2 else np.nan,
                    "sym2": s2.re if s2 else np.nan, "f_sym2": s2.freq_hz if s2 else np.nan,
                    "f_sym1": s1.freq_hz if s1 else np.nan, "other": max(others),
                    "closed_L": int(n_closed), "x": op.x, "p": pv})
    return out


def _fmt(row) -> str:
    cells = []
    for r in row:
        if r is None:
            cells.append("      (no steady state)      ")
        else:
            cells.append(f"{r['sym1']:+6.2f} {r['sym2']:+6.2f} {r['asym2']:+6.2f} "
                         f"{r['other']:+6.2f} [{r['closed_L']}]")
    return " | ".join(cells)


SWEEP_KMH = (72, 65, 60, 55, 50, 45, 40, 35, 30, 25, 20, 15, 12, 10, 8, 6, 5, 4, 3)


def _crossings(v, re) -> str:
    """Speeds (km/h) where ``re`` changes sign (linear interpolation), as text."""
    out = []
    for k in range(len(v) - 1):
        a, b = re[k], re[k + 1]
        if np.isfinite(a) and np.isfinite(b) and (a > 0) != (b > 0):
            out.append(f"{v[k] + (v[k + 1] - v[k]) * a / (a - b):.1f}")
    return ",".join(out) if out else ("all >0" if np.all(re > 0) else "none")


def speed_table(name: str, values, designs=("original", "d2", "d3")) -> None:
    """Per design and value of ``name``: sign-change speeds and max Re of sym1, sym2,
    asym2 over :data:`SWEEP_KMH` (mean μ, e_z = 0.47 mm)."""
    from plant.frame.model import frame_model
    from plant.frame.sweeps import speed_sweep

    p = preset("thesis-ch5-frame")
    print(f"{name}: sign changes of Re (km/h) and max Re (1/s) at (km/h), "
          f"speeds {SWEEP_KMH[0]}-{SWEEP_KMH[-1]} km/h")
    for d in designs:
        m = frame_model(d, p)
        for val in values:
            rows = speed_sweep(m, p.replace(**{name: val}), [kmh_to_ms(v) for v in SWEEP_KMH])
            cells = []
            for lab in ("sym1", "sym2", "asym2"):
                re = np.array([(mode_by_label(r["modes"], lab) or _NAN).re for r in rows])
                k = int(np.nanargmax(re))
                cells.append(f"{lab}: {_crossings(SWEEP_KMH, re)}; max {re[k]:+.2f} at "
                             f"{SWEEP_KMH[k]}")
            fb = rows[SWEEP_KMH.index(20)]["outputs"]["F_B"]
            print(f"  {d:9s} {name} = {val:g}: " + " | ".join(cells)
                  + f" | F_B(20 km/h) {fb / 1e3:.1f} kN", flush=True)


class _Nan:
    re = float("nan")


_NAN = _Nan()


def main(argv: list[str] | None = None) -> None:
    """Print the sensitivity table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=None, help="comma-separated parameter names")
    ap.add_argument("--speed-table", default=None, metavar="NAME=V1,V2,...",
                    help="instead: crossings over 72-3 km/h for original, d2, d3, e.g. "
                    "k_stop=5e7,1e7")
    args = ap.parse_args(argv)
    if args.speed_table:
        name, vals = args.speed_table.split("=")
        speed_table(name, [float(v) for v in vals.split(",")])
        return
    only = None if args.only is None else set(args.only.split(","))
    p = preset("thesis-ch5-frame")
    base_opts = FrameOptions(friction_law=p.friction_law, mu_level=p.mu_level)
    model = _model(base_opts)
    base = _row(model, p)
    base_states = [(r["x"], r["p"]) for r in base]
    print("cells per speed " + ", ".join(f"{v:g}" for v in SPEEDS_KMH) + " km/h: Re sym1, "
          "Re sym2, Re asym2, max Re of the other modes < 60 Hz (1/s) [closed contacts "
          "left]")
    print(f"{'preset':>22s}: {_fmt(base)}   f(sym1) = "
          + ", ".join(f"{r['f_sym1']:.1f}" for r in base) + " Hz, f(sym2) = "
          + ", ".join(f"{r['f_sym2']:.1f}" for r in base) + " Hz")
    for name, vals in PARAM_VALUES.items():
        if only and name not in only:
            continue
        for v in vals[1:]:
            row = _row(model, p.replace(**{name: v}), base_states)
            print(f"{name + ' = ' + format(v, 'g'):>22s}: {_fmt(row)}", flush=True)
    for name, vals in OPTION_VALUES.items():
        if only and name not in only:
            continue
        for v in vals[1:]:
            m = _model(replace(base_opts, **{name: v}))
            print(f"{name + ' = ' + format(v, 'g'):>22s}: {_fmt(_row(m, p))}",
                  flush=True)
    for name, vals in GEOMETRY_VALUES.items():
        if only and name not in only:
            continue
        for v in vals[1:]:
            fp = FRAME_PRESETS[base_opts.preset]
            key = f"{fp.name}-{name}-{v:g}"
            FRAME_PRESETS[key] = replace(fp, name=key,
                                         geometry=replace(fp.geometry, **{name: v}))
            m = _model(replace(base_opts, preset=key))
            print(f"{name + ' = ' + format(v, 'g'):>22s}: {_fmt(_row(m, p))}",
                  flush=True)


if __name__ == "__main__":
    main()
