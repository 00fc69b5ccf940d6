"""Design 2: stability of the four-magnet lever against the lever factor on ``a``.

Fig. 6.1 shows the stops moved outwards but gives no dimensions, so the factor of
Design 2 on the lateral lever ``a`` is a choice. This scan (thesis-ch5-lever4, default
kappa, 1-120 km/h, v_eps = 0) gives the largest Re(lambda) of each mode against the
factor; ``d2`` uses 0.5 (every factor <= 0.7 is stable everywhere at the default kappa).
Writes ``d2_lever_scan.csv`` into ``--out`` (default experiments/lever4/results).

Run: ``python experiments/lever4/d2_lever_scan.py``.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path

import numpy as np

from plant.atomic_io import atomic_write_text
from plant.designs import Design
from plant.lever4 import four_magnet_lever_model
from plant.pattern_map import pattern_map
from plant.presets import preset
from plant.units import kmh_to_ms


def run(out: Path) -> list[list]:
    """Scan the lever factor; write and return the rows."""
    base = preset("thesis-ch5-lever4").replace(v_eps=0.0)
    speeds = kmh_to_ms(np.linspace(1.0, 120.0, 239))
    rows = []
    for factor in np.round(np.arange(0.3, 1.0001, 0.05), 2):
        design = Design(f"a x {factor:g}", "lever factor scan", lever_factor=float(factor))
        pm = pattern_map(four_magnet_lever_model(base, design), base,
                         {"kappa": [base.kappa], "v": speeds})
        worst = np.nanmax(pm.re[0], axis=0)
        rows.append([f"{factor:g}", *[f"{w:.4f}" for w in worst],
                     "yes" if worst.max() < 0 else "no"])
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["lever_factor", *[f"max_re_{m}" for m in pm.patterns], "stable_everywhere"])
    w.writerows(rows)
    atomic_write_text(out / "d2_lever_scan.csv", buf.getvalue())
    return rows


def main() -> None:
    """Command-line entry."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for r in run(args.out):
        print(*r)


if __name__ == "__main__":
    main()
