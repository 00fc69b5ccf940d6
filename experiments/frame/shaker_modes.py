"""Frame modes under the thesis' shaker / FE boundary conditions (2.3) vs the braking state.

Thesis 2.3: the FE modal analysis and the shaker test (8 Hz and 28 Hz asymmetric modes)
use the brake *without magnetic forces*: pole shoes sliding on the rail (inclined plane on
the shaker), i.e. vertically constrained, and the mechanical stops fixed in x and y. The
modes are identified from bending moments about the vertical axis (Fig. 2.15): at both
frequencies the left and right connecting beams bend in phase opposition and the rods'
centre moments are ≈ 0; at 8 Hz the right-eccentric moments of the front and rear track
rods are in phase, at 28 Hz in phase opposition.

This script prints, for preset ``thesis-ch5`` (unreduced frame, linear supports of
:mod:`plant.frame.supports`):

1. the shaker/FE BCs (no magnets, vertical contacts at j1/j2/jZG, stops fixed x+y with
   the preset stop stiffness and rigidly, 1e10 N/m),
2. the braking state (magnetic centring, x-stops, lateral clearance open) and the braking
   state with the stops also fixed laterally,

each mode with the label of :func:`plant.frame.modes.label_modes`, the thesis' bending-
moment criterion (connecting beams L/R in their own mirrored convention opposite =
asymmetric; rod centre/eccentric moment ratio and L/R of the eccentric moments in global
signs; front/rear right-eccentric in phase = the thesis' 8 Hz type, opposite = its 28 Hz
type; curvatures dθ_z/ds of the beam elements ∝ M_z), and then what-if stiffness factors
on every section (equal mass; 1.2 = Design 1) and those that would put the shaker asym1
at 8 Hz or the shaker asym2 at 28 Hz, with the braking-state frequencies of those frames.

Run ``python -m experiments.frame.shaker_modes`` from the repository root (~10 s).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import scipy.linalg as sla
from scipy.optimize import brentq

from plant.frame import PRESETS, BrakingSupports, assemble_frame, full_modes
from plant.frame.assembly import FrameModel, massless_condensation
from plant.frame.shaker import member_curvature
from plant.frame.supports import support_stiffness

N_MODES = 8


def _shapes(model: FrameModel, springs, n: int):
    K = np.asarray(model.K) + support_stiffness(model, springs)
    T = massless_condensation(K, np.asarray(model.M))
    w2, V = sla.eigh(T.T @ K @ T, T.T @ model.M @ T, subset_by_index=(0, n - 1))
    return np.sqrt(np.maximum(w2, 0)) / (2 * np.pi), T @ V


def _criterion(model: FrameModel, x: np.ndarray) -> str:
    """The thesis' bending-moment reading of one mode shape."""
    _, kl = member_curvature(model, x, "beam_L", 0)
    _, kr = member_curvature(model, x, "beam_R", 0)
    # mid-beam moments (middle element) of left and right connecting beams, each in its
    # own side's (mirrored) convention, as strain gauges on the outer faces read them
    ml, mr = kl[len(kl) // 2], -kr[len(kr) // 2]
    beams = "beams L/R opposite" if ml * mr < 0 else "beams L/R same"
    out = [beams]
    ecc = {}
    for rod in ("rod_front", "rod_rear"):
        yy, kk = member_curvature(model, x, rod, 1)
        right = kk[np.argmin(np.abs(yy + 0.30))]   # right-eccentric (y ≈ -0.3 m)
        left = kk[np.argmin(np.abs(yy - 0.30))]
        centre = float(np.interp(0.0, yy, kk))
        ecc[rod] = right
        out.append(f"{rod[4:]}: centre/ecc {abs(centre) / max(abs(right), abs(left), 1e-30):.2f}"
                   f", L/R {'opp' if left * right < 0 else 'same'}")
    fr = ecc["rod_front"] * ecc["rod_rear"]
    out.append("front/rear right-ecc " + ("in phase (thesis 8 Hz)" if fr > 0 else
                                          "opposite (thesis 28 Hz)"))
    return "; ".join(out)


def _table(title: str, model: FrameModel, springs) -> dict[str, float]:
    print(f"\n{title}")
    f, X = _shapes(model, springs, N_MODES)
    labels = {m.index: m for m in full_modes(model, springs, N_MODES)}
    got = {}
    for k in range(N_MODES):
        m = labels.get(k)
        lab = m.label if m else "?"
        pat = " ".join(f"{v:+.2f}" for v in m.pattern) if m else ""
        print(f"  {f[k]:7.2f} Hz  {lab:>8}  j1 pattern {pat:>23}  {_criterion(model, X[:, k])}")
        got.setdefault(lab, f[k])
    return got


def _shaker_springs(k_stop: float):
    return BrakingSupports(k_centring=0.0, k_stop_x=k_stop, k_stop_y=k_stop).springs()


def main() -> None:
    """Print the tables."""
    preset = PRESETS["thesis-ch5"]
    model = assemble_frame(preset.geometry, preset.sections)
    ks = preset.supports.k_stop_x
    print(f"preset thesis-ch5: frame mass {model.total_mass:.1f} kg, k_stop {ks:.3g} N/m, "
          f"k_centring {preset.supports.centring():.4g} N/m per endpiece")
    _table("shaker/FE BCs: no magnets, vertical contacts, stops fixed x+y (preset k_stop)",
           model, _shaker_springs(ks))
    _table("shaker/FE BCs with rigid stops (1e10 N/m)", model, _shaker_springs(1e10))
    _table("braking state (magnetic centring, x-stops, lateral clearance open)", model,
           preset.supports.springs())
    _table("braking state with the stops also fixed laterally", model,
           replace(preset.supports, k_stop_y=ks).springs())

    def bare_freq(s: float, label_index: int) -> float:
        m = assemble_frame(preset.geometry, preset.sections.scaled(s))
        f, _ = _shapes(m, _shaker_springs(ks), N_MODES)
        return f[label_index]

    # what-if: stiffness factor that puts the shaker's 1st mode (racking) at 8 Hz and
    # its asym2 (thesis criterion: front/rear opposite) at 28 Hz
    f1, X1 = _shapes(model, _shaker_springs(ks), N_MODES)
    crit = [_criterion(model, X1[:, k]) for k in range(N_MODES)]
    i_asym2 = next(k for k in range(1, N_MODES)
                   if crit[k].startswith("beams L/R opposite")
                   and crit[k].endswith("(thesis 28 Hz)"))
    print(f"\nshaker asym1 = mode 0 ({f1[0]:.2f} Hz), asym2 by the thesis criterion = mode "
          f"{i_asym2} ({f1[i_asym2]:.2f} Hz)")
    cases = [(1.2, "Design 1")]
    for target, idx, name in ((8.0, 0, "shaker asym1 = 8 Hz"),
                              (28.0, i_asym2, "shaker asym2 = 28 Hz")):
        cases.append((brentq(lambda s, i=idx, t=target: bare_freq(s, i) - t, 0.05, 200.0,
                             xtol=1e-4), name))
    for s, name in cases:
        m = assemble_frame(preset.geometry, preset.sections.scaled(s))
        br = {x.label: x.freq_hz for x in full_modes(m, preset.supports.springs(), N_MODES)}
        print(f"  {name}: stiffness x{s:.3g} -> shaker asym1 {bare_freq(s, 0):.2f}, asym2 "
              f"{bare_freq(s, i_asym2):.2f} Hz; braking state lateral "
              f"{br.get('lateral', np.nan):.2f}, asym1 {br.get('asym1', np.nan):.2f}, sym1 "
              f"{br.get('sym1', np.nan):.2f}, asym2 {br.get('asym2', np.nan):.2f} Hz")


if __name__ == "__main__":
    main()
