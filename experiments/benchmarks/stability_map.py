"""Benchmark: points per second of a 200 x 200 stability map of the single model.

Vectorised path: :func:`plant.maps.stability_map` (parameter grid, unrolled-Newton steady
states, AD Jacobians mapped over the grid, labelled stacked eigenvalues, thesis criteria).
Baseline, measured in the same run on a random subset and extrapolated: per point
``BrakeParams.replace`` -> :func:`plant.operating_point.find_steady_state` ->
``control.linearize`` of a python-control ``NonlinearIOSystem`` of the same model ->
``numpy.linalg.eigvals``. Prints both rates, their ratio, agreement of the stability
verdicts on the subset, and the peak resident memory.

Run: ``python -m experiments.benchmarks.stability_map [--n 200] [--naive 400]``.
Targets: >= 200 000 points/s and >= 50x the naive loop on 2 cores.
"""

from __future__ import annotations

import argparse
import resource
import time

import control
import numpy as np

from plant.maps import stability_map
from plant.models import get_model
from plant.operating_point import find_steady_state
from plant.params import BrakeParams


def _naive_point(model, sys, params):
    op = find_steady_state(model, params)
    lin = control.linearize(sys, op.x, op.u, params={"p": op.p})
    return np.linalg.eigvals(lin.A)


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark and print the numbers; returns them as a dict."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="grid points per axis")
    ap.add_argument("--naive", type=int, default=400, help="points of the naive subset")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--model", default="single", help="model name (default single)")
    args = ap.parse_args(argv)
    p = BrakeParams()
    m = get_model(args.model, p)
    xs = ("C_rot", np.linspace(0.5, 3.0, args.n))
    ys = ("k_mu", np.linspace(-0.1, 0.05, args.n))
    n_pts = args.n * args.n

    t0 = time.perf_counter()
    smap = stability_map(m, p, xs, ys, chunk=n_pts)  # first call builds and maps
    t_first = time.perf_counter() - t0
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        smap = stability_map(m, p, xs, ys, chunk=n_pts)
        times.append(time.perf_counter() - t0)
    t_vec = min(times)
    rate_vec = n_pts / t_vec

    sys = control.nlsys(
        lambda t, x, u, params: np.asarray(m.f(x, u, params["p"])).ravel(),
        None, inputs=1, outputs=m.n_states, states=m.n_states, params={"p": None},
    )
    rng = np.random.default_rng(0)
    idx = rng.choice(n_pts, size=min(args.naive, n_pts), replace=False)
    iy, ix = np.unravel_index(idx, (args.n, args.n))
    t0 = time.perf_counter()
    agree = 0
    for i, j in zip(iy, ix):
        params = p.replace(C_rot=float(xs[1][j]), k_mu=float(ys[1][i]))
        lam = _naive_point(m, sys, params)
        agree += bool(np.max(lam.real) < 0) == bool(smap.stable[i, j])
    t_naive = time.perf_counter() - t0
    rate_naive = len(idx) / t_naive
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out = {
        "points": n_pts, "vectorised_s": t_vec, "first_call_s": t_first,
        "vectorised_points_per_s": rate_vec, "naive_points": len(idx),
        "naive_points_per_s": rate_naive, "naive_extrapolated_s": n_pts / rate_naive,
        "speedup": rate_vec / rate_naive, "verdicts_agree": agree / len(idx),
        "peak_rss_mb": peak_mb,
    }
    print(f"stability map {args.n}x{args.n} = {n_pts} points, model {args.model}, "
          "steady states incl.")
    print(f"  vectorised : {t_vec * 1e3:8.1f} ms (best of {args.repeat}; first call incl. "
          f"building {t_first * 1e3:.0f} ms) -> {rate_vec:12,.0f} points/s")
    print(f"  naive loop : {len(idx)} points in {t_naive:.2f} s -> {rate_naive:12,.0f} points/s"
          f" (extrapolated {n_pts / rate_naive:.1f} s for the map)")
    print(f"  speed-up   : {rate_vec / rate_naive:,.0f}x   (targets: >= 200,000 points/s, "
          f">= 50x)")
    print(f"  stability verdicts agree on the subset: {100 * agree / len(idx):.1f} %")
    print(f"  peak resident memory: {peak_mb:.0f} MB")
    return out


if __name__ == "__main__":
    main()
