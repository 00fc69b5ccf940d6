"""Calibrate the lateral-friction share kappa of the four-magnet lever against Fig. 5.3.

Thesis 5.2 / Fig. 5.3 (original design, mean mu, Table 5.3): Re(lambda_4) of the 2nd
asymmetric mode is positive below about 70 km/h, largest near 20 km/h and negative again
below about 10 km/h. For each shape variant of the 1st symmetric mode (``inphase``,
``counterphase``) this script scans kappa, finds the asym2 band and its peak, and scores

    cost = sum over (low edge, peak, high edge) of ln(model / thesis)^2,
    thesis = (10, 20, 70) km/h,

and also the low-speed score (low edge and peak only, the two features kappa controls
directly through the l^2 kappa mu F_N / v damping). Writes ``kappa_calibration.csv`` and
``kappa_calibration.json`` into ``--out`` (default experiments/lever4/results) and prints
the best kappa per variant and score.

Run: ``python experiments/lever4/calibrate_kappa.py``.
"""

from __future__ import annotations

import argparse
import csv
import io
import math
from pathlib import Path

import numpy as np

from plant.atomic_io import atomic_write_json, atomic_write_text
from plant.lever4 import SYM_SHAPES, FrameParams, four_magnet_lever_model
from plant.pattern_map import pattern_map
from plant.presets import preset
from plant.units import kmh_to_ms

THESIS_KMH = {"low": 10.0, "peak": 20.0, "high": 70.0}
"""Fig. 5.3 features of Re(lambda_4) (km/h)."""


def features(speeds_kmh: np.ndarray, re: np.ndarray) -> dict[str, float]:
    """Lowest and highest unstable speed and the speed of the peak (NaN if stable)."""
    un = re > 0
    if not un.any():
        return {"low": math.nan, "peak": math.nan, "high": math.nan, "max_re": float(re.max())}
    return {"low": float(speeds_kmh[un].min()), "peak": float(speeds_kmh[np.argmax(re)]),
            "high": float(speeds_kmh[un].max()), "max_re": float(re.max())}


def score(f: dict[str, float], keys) -> float:
    """Sum of squared log ratios to the thesis features (inf if stable)."""
    if any(math.isnan(f[k]) for k in keys):
        return math.inf
    return float(sum(math.log(f[k] / THESIS_KMH[k]) ** 2 for k in keys))


def run(out: Path) -> dict:
    """Scan kappa for both symmetric-shape variants; write and return the results."""
    base = preset("thesis-ch5-lever4").replace(v_eps=0.0)
    speeds = np.linspace(1.0, 150.0, 1193)
    kappas = np.round(np.arange(0.0, 0.3001, 0.005), 3)
    rows, best = [], {}
    for shape in SYM_SHAPES:
        model = four_magnet_lever_model(base, "original", FrameParams(sym_shape=shape))
        pm = pattern_map(model, base, {"kappa": kappas, "v": kmh_to_ms(speeds)}, threads=2)
        j = pm.patterns.index("asym2")
        scored = []
        for i, k in enumerate(kappas):
            f = features(speeds, pm.re[i, :, j])
            s_all, s_low = score(f, ("low", "peak", "high")), score(f, ("low", "peak"))
            rows.append([shape, f"{k:g}", f["low"], f["peak"], f["high"], f["max_re"],
                         s_all, s_low])
            scored.append((k, f, s_all, s_low))
        b_all = min(scored, key=lambda t: t[2])
        b_low = min(scored, key=lambda t: t[3])
        best[shape] = {
            "all_features": {"kappa": float(b_all[0]), **b_all[1], "cost": b_all[2]},
            "low_speed_features": {"kappa": float(b_low[0]), **b_low[1], "cost": b_low[3]},
        }
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["sym_shape", "kappa", "low_kmh", "peak_kmh", "high_kmh", "max_re_per_s",
                "cost_all", "cost_low_speed"])
    for r in rows:
        w.writerow([r[0], r[1], *[f"{x:.4g}" for x in r[2:]]])
    atomic_write_text(out / "kappa_calibration.csv", buf.getvalue())
    data = {"thesis_kmh": THESIS_KMH, "preset": "thesis-ch5-lever4", "v_eps": 0.0,
            "best": best}
    atomic_write_json(out / "kappa_calibration.json", data)
    return data


def main() -> None:
    """Command-line entry."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    data = run(args.out)
    for shape, b in data["best"].items():
        for crit, r in b.items():
            print(f"{shape:12s} {crit:18s} kappa = {r['kappa']:.3f}: asym2 unstable "
                  f"{r['low']:.1f}-{r['high']:.1f} km/h, peak {r['peak']:.1f} km/h "
                  f"(Re {r['max_re']:.2f} 1/s), cost {r['cost']:.3f}")


if __name__ == "__main__":
    main()
