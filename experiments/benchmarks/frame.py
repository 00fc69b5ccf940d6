"""Benchmark of the four-magnet frame model.

Run ``python -m experiments.benchmarks.frame [--quick]`` from the repository root.

Reports, with the solver settings:

1. eigen-analysis at 100 speeds (100 -> 1 km/h) for the original design: steady state by
   Newton warm-started from the previous speed + exact AD Jacobian + dense eigenvalues
   (scipy.linalg.eig, 88 states) + mode labels;
2. a 60 x 40 speed–e_z stability map for four designs (``stability_map``: per speed one
   batched Newton over the 40 e_z columns with ``casadi.Function.map``, warm-started
   from the previous speed, fallback chain for columns it misses; max Re of all modes
   below 60 Hz from one vectorised eigenvalue call per speed, no labels);
3. an 8 s braking manoeuvre from 43.2 km/h (CVODES BDF, rtol 1e-6, atol 1e-9, exact AD
   Jacobian, output every 1 ms).

Ratios are against a baseline measured in the same run: one steady state + one
labelled eigen-analysis from a cold start (options ``--quick`` shrinks the grid).
Peak memory is the process' maximum resident set size. Each figure is given as wall time
and as this process' CPU time (``time.process_time``; on a shared, loaded machine the CPU
time is the better measure of the cost).
"""

from __future__ import annotations

import argparse
import os
import resource
import time

import numpy as np

from plant.frame.linear_modes import frame_modes
from plant.frame.manoeuvre import braking_manoeuvre
from plant.frame.model import frame_model
from plant.frame.stability_map import stability_map
from plant.frame.steady import frame_steady_state
from plant.frame.sweeps import speed_sweep
from plant.presets import preset
from plant.units import kmh_to_ms


def _clock() -> np.ndarray:
    """(wall, CPU) seconds."""
    return np.array([time.perf_counter(), time.process_time()])


def _fmt(t: np.ndarray) -> str:
    return f"{t[0]:.2f} s wall / {t[1]:.2f} s CPU"


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv: list[str] | None = None) -> None:
    """Run the three benchmarks and print a table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 x 8 map, 20 speeds, 2 s run")
    ap.add_argument("--skip-manoeuvre", action="store_true", help="skip the braking run")
    ap.add_argument("--only-map", action="store_true", help="only the stability maps")
    args = ap.parse_args(argv)
    p = preset("thesis-ch5-frame")
    n_v, n_e, n_s, t_end = (10, 8, 20, 2.0) if args.quick else (60, 40, 100, 8.0)

    t0 = _clock()
    models = {d: frame_model(d, p) for d in ("original", "d1", "d2", "d3")}
    t_build = _clock() - t0

    m = models["original"]
    t0 = _clock()
    op = frame_steady_state(m, p)
    frame_modes(m, op)
    t_base = _clock() - t0

    t0 = _clock()
    if not args.only_map:
        speed_sweep(m, p, kmh_to_ms(np.linspace(100, 1, n_s)))
    t_sweep = _clock() - t0

    speeds = kmh_to_ms(np.linspace(72, 2, n_v))
    ezs = np.linspace(0.0, 1.0e-3, n_e)
    t0 = _clock()
    maps = {}
    for name, mm in models.items():
        maps[name] = stability_map(mm, p, speeds, ezs, labels=())
    t_map = _clock() - t0

    t_run, summary = np.full(2, np.nan), None
    if not (args.skip_manoeuvre or args.only_map):
        t0 = _clock()
        _, summary = braking_manoeuvre(m, p, t_end=t_end)
        t_run = _clock() - t0

    print(f"CPU load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"model build (4 designs, 88 states each): {_fmt(t_build)}")
    print(f"baseline: one steady state + labelled eigen-analysis (cold): {_fmt(t_base)}")
    print(f"eigen-analysis at {n_s} speeds: {_fmt(t_sweep)} "
          f"({t_sweep[1] / n_s * 1e3:.1f} ms CPU per speed, "
          f"{t_sweep[1] / t_base[1]:.1f} x baseline)")
    print(f"{n_v} x {n_e} speed-e_z map, 4 designs: {_fmt(t_map)} "
          f"({t_map[1] / (4 * n_v * n_e) * 1e3:.2f} ms CPU per point, "
          f"{t_map[1] / t_base[1]:.0f} x baseline)")
    for name, mp in maps.items():
        ok = mp["converged"]
        unstable = np.mean(mp["max_re"][ok] > 0)
        print(f"  {name:9s} converged {ok.mean() * 100:5.1f} %  unstable share "
              f"{unstable * 100:5.1f} %  max Re {np.nanmax(mp['max_re']):+.2f} 1/s, "
              f"median {np.nanmedian(mp['max_re']):+.2f}")
    if summary is not None:
        print(f"{t_end:g} s braking manoeuvre: {_fmt(t_run)} ({t_run[1] / t_end:.1f} x real "
              f"time in CPU); stop-contact losses {summary.stop_contact_losses}")
    print(f"peak memory (max RSS): {_rss_mb():.0f} MB")


if __name__ == "__main__":
    main()
