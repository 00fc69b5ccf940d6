"""Speed sweeps of the frame designs (numbers for plant/frame/NOTES.md): modes, contacts, forces.

Run ``python -m experiments.frame.design_sweep original,d1,d2,d3 [kappa,...]`` from the
repository root (preset ``thesis-ch5-frame``: mean mu, e_z = 0.47 mm).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from plant.frame.model import frame_model
from plant.frame.sweeps import speed_sweep
from plant.presets import preset
from plant.units import kmh_to_ms, ms_to_kmh

SPEEDS_KMH = np.array([72, 60, 50, 40, 30, 25, 20, 15, 10, 7, 5, 3])
LABELS = ("lateral", "asym1", "sym1", "asym2")


def main(argv: list[str]) -> None:
    """Print, per design and kappa, F_B, F_N, closed contacts per side and the modes."""
    designs = argv[0].split(",") if argv else ["original", "d1", "d2", "d3"]
    kappas = [float(k) for k in (argv[1] if len(argv) > 1 else "1.0").split(",")]
    for d in designs:
        for kappa in kappas:
            p = preset("thesis-ch5-frame").replace(kappa=kappa)
            m = frame_model(d, p)
            t = time.perf_counter()
            rows = speed_sweep(m, p, kmh_to_ms(SPEEDS_KMH))
            print(f"{d} kappa={kappa:g} ({time.perf_counter() - t:.1f} s)")
            for r in rows:
                by = {md.label: md for md in r["modes"]}
                nc = sum(1 for c, v in r["contacts"].items() if v["closed"] and c[0] in "AB")
                modes = " ".join(f"{lab}:{by[lab].freq_hz:.1f}/{by[lab].re:+.3f}"
                                 for lab in LABELS if lab in by)
                mx = max(md.re for md in r["modes"] if md.freq_hz < 60)
                print(f"  v={ms_to_kmh(r['v']):5.1f} F_B={r['outputs']['F_B'] / 1e3:6.2f} kN "
                      f"F_N={r['outputs']['F_N_total'] / 1e3:6.1f} kN closed/side={nc} "
                      f"{modes} maxRe={mx:+.3f}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
