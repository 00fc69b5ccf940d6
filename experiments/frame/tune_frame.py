"""Frame modes of preset thesis-ch5: braking state, bare frame, convergence, tuning.

Run: ``python experiments/frame/tune_frame.py [--retune] [--png PATH]``. Prints the
labelled modes of (1) the braking state (contacts, magnetic centring, x-stops),
(2) the thesis-2.3 FE boundary conditions without magnets (vertical contacts, stops fixed
in x and y), (3) the free frame, then the Craig–Bampton / free-interface convergence, and
writes a top view of the first braking-state mode shapes.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from plant.frame import (
    PRESETS,
    BrakingSupports,
    assemble_frame,
    convergence_study,
    full_modes,
    magnetic_centring_stiffness,
    tune_sections,
)
from plant.frame.assembly import massless_condensation
from plant.frame.presets import START_SECTIONS, FramePreset
from plant.frame.supports import support_stiffness


def _table(title: str, modes: list) -> None:
    print(f"\n{title}")
    print(f"{'label':>8} {'f (Hz)':>8}  pattern (A1, B1, C1, D1 outward)  lat.share strain")
    for m in modes:
        pat = " ".join(f"{v:+.2f}" for v in m.pattern)
        print(f"{m.label:>8} {m.freq_hz:8.2f}  {pat:>28}  {m.lateral_share:8.3f} "
              f"{m.strain_share:6.3f}")


def _plot(model, springs, path: str, n: int = 4) -> None:
    K = np.asarray(model.K) + support_stiffness(model, springs)
    T = massless_condensation(K, np.asarray(model.M))
    import scipy.linalg as sla

    w2, V = sla.eigh(T.T @ K @ T, T.T @ model.M @ T, subset_by_index=(0, n - 1))
    X = T @ V
    xyz = model.node_xyz
    fig, axes = plt.subplots(1, n, figsize=(4 * n, 4))
    labels = {m.index: m.label for m in full_modes(model, springs, n)}
    for k, ax in enumerate(axes):
        u = X[:, k].reshape(-1, 6)[:, :2]
        u = 0.15 * u / np.abs(u).max()
        ax.plot(xyz[:, 1], xyz[:, 0], ".", color="0.7")
        ax.plot(xyz[:, 1] + u[:, 1], xyz[:, 0] + u[:, 0], ".", color="C3")
        f = np.sqrt(max(w2[k], 0)) / (2 * np.pi)
        ax.set_title(f"{labels.get(k, '?')}  {f:.1f} Hz")
        ax.set_xlabel("y (m)")
        ax.invert_xaxis()
        ax.set_aspect("equal")
    axes[0].set_ylabel("x (m), front up")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    print(f"\nwrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--retune", action="store_true", help="re-run the section tuning")
    ap.add_argument("--png", default="frame_modes.png", help="output PNG path")
    args = ap.parse_args()
    preset = PRESETS["thesis-ch5"]
    if args.retune:
        t0 = time.perf_counter()
        tuned, values, freqs = tune_sections(
            FramePreset("start", sections=START_SECTIONS), weights={"asym1": 0.3}
        )
        print(f"tuning took {time.perf_counter() - t0:.1f} s; values:")
        for k, v in values.items():
            print(f"  {k} = {v:.3g} m^4")
        print("  reached:", {k: round(v, 2) for k, v in freqs.items() if k[0] in "las"})
        preset = tuned
    model = assemble_frame(preset.geometry, preset.sections)
    print(f"frame mass {model.total_mass:.1f} kg, {model.n_dof} DoF, "
          f"k_centring {preset.supports.centring():.4g} N/m per endpiece")
    braking = preset.supports.springs()
    _table("braking state (contacts closed, magnetic centring, x-stops A/C closed)",
           full_modes(model, braking, 8))
    bare = BrakingSupports(k_centring=0.0, k_stop_y=preset.supports.k_stop_x).springs()
    _table("bare frame, thesis 2.3 FE boundary conditions (no magnets, stops fixed x+y)",
           full_modes(model, bare, 8))
    _table("free frame (elastic modes after six rigid-body modes)",
           full_modes(model, [("stop_A", "x", 1e-9)], 12)[6:])
    for basis, counts in (("craig-bampton", (0, 4, 8, 12, 16)),
                          ("free-interface", (8, 16, 24, 32, 48))):
        print(f"\nconvergence, basis {basis} (braking state)")
        print(f"{'n_modes':>7} {'n_q':>4} {'lateral':>8} {'asym1':>8} {'sym1':>8} {'asym2':>8}"
              f" {'max chg':>8} {'max err':>8}")
        t0 = time.perf_counter()
        for r in convergence_study(model, braking, basis, counts):
            print(f"{r['n_modes']:7.0f} {r['n_q']:4.0f} {r['f_lateral']:8.3f} {r['f_asym1']:8.3f}"
                  f" {r['f_sym1']:8.3f} {r['f_asym2']:8.3f} {r['max_rel_change']:8.4f}"
                  f" {r['max_rel_err']:8.4f}")
        print(f"  ({time.perf_counter() - t0:.2f} s)")
    print("\nsensitivity: endpiece air gap z (lowers the flux and the centring stiffness)")
    print(f"{'z (mm)':>7} {'k_c (N/m)':>10} {'lateral':>8} {'asym1':>8} {'sym1':>8} {'asym2':>8}")
    for z in (0.0, 0.2, 0.47, 1.0):
        kc = magnetic_centring_stiffness(z=z * 1e-3)
        got = {m.label: m.freq_hz for m in full_modes(
            model, replace(preset.supports, k_centring=kc).springs(), 8)}
        print(f"{z:7.2f} {kc:10.4g} " + " ".join(
            f"{got.get(k, float('nan')):8.2f}" for k in ("lateral", "asym1", "sym1", "asym2")))
    _plot(model, braking, args.png)


if __name__ == "__main__":
    main()
