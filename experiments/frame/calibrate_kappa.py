"""Calibrate the lateral-friction share ``kappa`` of the frame model against Fig. 5.3.

Run ``python -m experiments.frame.calibrate_kappa`` from the repository root.

Fig. 5.3 (original design, mean mu, e_z = 0.47 mm): Re(lambda_4) of the 2nd asymmetric
mode is > 0 below about 70 km/h, largest near 20 km/h and negative again below about
10 km/h. ``kappa`` only acts through the lateral friction damping ~ kappa mu F_N / v, which
sets the *lower* crossing; the calibration target is therefore the lower crossing speed
10 km/h. For each kappa of a grid the script prints the upper and lower crossing speeds
and the peak (speed, Re) and picks the kappa whose lower crossing is closest to 10 km/h.
"""

from __future__ import annotations

import argparse

import numpy as np

from plant.frame.linear_modes import mode_by_label
from plant.frame.model import frame_model
from plant.frame.sweeps import speed_sweep
from plant.presets import preset
from plant.units import kmh_to_ms

SPEEDS_KMH = np.array([80, 70, 60, 55, 50, 45, 40, 30, 25, 20, 15, 12, 10, 8, 7, 6, 5, 4, 3, 2])


def crossings(v_kmh: np.ndarray, re: np.ndarray) -> tuple[float, float]:
    """Upper and lower zero crossings (km/h) of Re along decreasing speed (NaN if none)."""
    up = lo = float("nan")
    pos = re > 0
    for k in range(1, len(re)):
        if pos[k] and not pos[k - 1] and np.isnan(up):
            up = float(np.interp(0, [re[k - 1], re[k]], [v_kmh[k - 1], v_kmh[k]]))
        if pos[k - 1] and not pos[k]:
            lo = float(np.interp(0, [re[k], re[k - 1]], [v_kmh[k], v_kmh[k - 1]]))
    return up, lo


def main(argv: list[str] | None = None) -> None:
    """Print the crossing table and the calibrated kappa."""
    ap = argparse.ArgumentParser(description="kappa calibration against Fig. 5.3")
    ap.add_argument("--kappas", default="0.05,0.15,0.3,0.5,0.75,1.0")
    args = ap.parse_args(argv)
    base = preset("thesis-ch5-frame")
    model = frame_model("original", base)
    best = None
    print("kappa  upper(km/h)  lower(km/h)  peak v(km/h)  peak Re(1/s)")
    for kappa in (float(k) for k in args.kappas.split(",")):
        rows = speed_sweep(model, base.replace(kappa=kappa), kmh_to_ms(SPEEDS_KMH))
        re = np.array([(mode_by_label(r["modes"], "asym2") or _nan()).re for r in rows])
        up, lo = crossings(SPEEDS_KMH, re)
        k = int(np.nanargmax(re))
        print(f"{kappa:5.2f}  {up:11.1f}  {lo:11.1f}  {SPEEDS_KMH[k]:12.0f}  {re[k]:+12.2f}")
        err = abs(lo - 10.0) if np.isfinite(lo) else np.inf
        if best is None or err < best[0]:
            best = (err, kappa)
    print(f"calibrated kappa (lower crossing closest to 10 km/h): {best[1]:g}")


def _nan():
    class _M:
        re = float("nan")

    return _M()


if __name__ == "__main__":
    main()
