"""Re(lambda) against speed for every design of the four-magnet lever model.

For each design (original, d1, d2, d3, parallel) and each lateral-friction share
(calibrated default kappa = 0.15 for the ``inphase`` frame, 0.11 for ``counterphase``;
kappa = 0; kappa = 1) the leading eigenvalue of every
sign-pattern mode (asym1, sym1, asym2, sym2) is computed over 1-120 km/h with the
chapter-5 parameter set (preset ``thesis-ch5-lever4``, mean mu fit (2.3); v_eps = 0, the
exact Coulomb law, since linearisations are taken at v > 0). Writes, into ``--out``
(default experiments/lever4/results):

- ``re_vs_speed_<design>.csv``: speed_kmh, then re_<mode>_k<kappa> and f_<mode>_k<kappa>;
- ``re_vs_speed_<design>.png``: one panel per kappa, Re(lambda) of each mode;
- ``unstable_bands.csv`` / ``unstable_bands.json``: the speed bands (km/h) where each
  mode of each design is unstable, per kappa.

Run: ``python experiments/lever4/speed_sweep.py [--sym-shape counterphase] [--out DIR]``.
Compare thesis Fig. 5.3
(original: Re(lambda_4) > 0 below ~70 km/h, peak ~20 km/h, < 0 below ~10 km/h) and
Figs. 6.6-6.9 (designs).
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from plant.atomic_io import atomic_savefig, atomic_write_json, atomic_write_text
from plant.lever4 import KAPPA_CALIBRATED, SYM_SHAPES, FrameParams, four_magnet_lever_model
from plant.pattern_map import pattern_map, unstable_bands
from plant.presets import preset
from plant.units import kmh_to_ms

DESIGNS = ("original", "d1", "d2", "d3", "parallel")


def kappas_for(sym_shape: str) -> dict[str, float]:
    """The three lateral-friction shares of the study: calibrated default, none, full."""
    return {"default": KAPPA_CALIBRATED[sym_shape], "none": 0.0, "full": 1.0}


def run(out: Path, sym_shape: str = "inphase") -> dict:
    """Compute and write everything; return the band table."""
    KAPPAS = kappas_for(sym_shape)
    base = preset("thesis-ch5-lever4").replace(v_eps=0.0)
    frame = FrameParams(sym_shape=sym_shape)
    speeds_kmh = np.linspace(1.0, 120.0, 477)
    kap = np.array(list(KAPPAS.values()))
    result: dict = {"preset": "thesis-ch5-lever4", "v_eps": 0.0, "sym_shape": sym_shape,
                    "speed_range_kmh": [1.0, 120.0], "kappa": KAPPAS, "bands": {}}
    band_rows = []
    for design in DESIGNS:
        model = four_magnet_lever_model(base, design, frame)
        pm = pattern_map(model, base, {"kappa": kap, "v": kmh_to_ms(speeds_kmh)}, threads=2)
        if not pm.ok.all():
            raise RuntimeError(f"{design}: steady state not converged")
        header = ["speed_kmh"]
        cols = [speeds_kmh]
        fig, axes = plt.subplots(1, len(KAPPAS), figsize=(13, 3.8), sharey=False)
        result["bands"][design] = {}
        for ik, (kname, kval) in enumerate(KAPPAS.items()):
            ax = axes[ik]
            result["bands"][design][kname] = {}
            for j, mode in enumerate(pm.patterns):
                re, f = pm.re[ik, :, j], pm.freq_hz[ik, :, j]
                header += [f"re_{mode}_k{kval:g}", f"f_{mode}_k{kval:g}"]
                cols += [re, f]
                ax.plot(speeds_kmh, re, label=f"{mode} ({np.median(f):.0f} Hz)")
                bands = unstable_bands(speeds_kmh, re)
                result["bands"][design][kname][mode] = bands
                band_rows.append([design, kname, kval, mode,
                                  "; ".join(f"{a:g}-{b:g}" for a, b in bands) or "stable",
                                  f"{np.nanmax(re):.3f}"])
            ax.axhline(0.0, color="k", lw=0.6)
            ax.set_xlim(0, 120)
            top = float(np.nanmax(pm.re[ik]))
            ax.set_ylim(max(float(np.nanmin(pm.re[ik])), -3.0 * max(abs(top), 1.0)) - 0.5,
                        top + 0.1 * max(abs(top), 1.0))
            ax.set_title(f"{design}, kappa = {kval:g} ({kname})")
            ax.set_xlabel("speed (km/h)")
            ax.grid(alpha=0.3)
            if ik == 0:
                ax.set_ylabel("Re(lambda) (1/s)")
        axes[-1].legend(fontsize=8)
        fig.tight_layout()
        atomic_savefig(fig, out / f"re_vs_speed_{design}.png", dpi=110)
        plt.close(fig)
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(header)
        for row in np.column_stack(cols):
            w.writerow([f"{x:.6g}" for x in row])
        atomic_write_text(out / f"re_vs_speed_{design}.csv", buf.getvalue())
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["design", "kappa_name", "kappa", "mode", "unstable_kmh", "max_re_per_s"])
    w.writerows(band_rows)
    atomic_write_text(out / "unstable_bands.csv", buf.getvalue())
    atomic_write_json(out / "unstable_bands.json", result)
    return result


def main() -> None:
    """Command-line entry."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=None,
                    help="output directory (default results/ or results/counterphase/)")
    ap.add_argument("--sym-shape", choices=SYM_SHAPES, default="inphase")
    args = ap.parse_args()
    out = args.out or Path(__file__).parent / "results" / (
        "" if args.sym_shape == "inphase" else args.sym_shape)
    out.mkdir(parents=True, exist_ok=True)
    res = run(out, args.sym_shape)
    KAPPAS = res["kappa"]
    for design, per in res["bands"].items():
        for kname, modes in per.items():
            txt = ", ".join(
                f"{m}: " + ("; ".join(f"{a:g}-{b:g}" for a, b in b_) or "stable")
                for m, b_ in modes.items()
            )
            print(f"{design:9s} kappa={KAPPAS[kname]:<5g} {txt}")


if __name__ == "__main__":
    main()
