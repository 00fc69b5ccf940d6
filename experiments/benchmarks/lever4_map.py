"""Benchmark: linearisation + eigenvalues of the four-magnet lever model per point.

Baseline (measured in the same run): the pointwise path every analysis uses,
``find_steady_state`` (damped Newton, compiled casadi functions) + ``linear_matrices``
(AD Jacobian) + ``numpy.linalg.eigvals`` per point. Compared with the vectorised path
:func:`plant.pattern_map.pattern_map` (through :func:`plant.batch.batch_linearize`) on a
100 x 100 speed x kappa map (thesis-ch5-lever4, 1-100 km/h, kappa 0-1): unrolled Newton
+ AD Jacobian mapped over columns (casadi virtual machine, and compiled to C with
``jit``), 1 and 2 threads, and eigenvalues of the per-pattern 3 x 3 blocks (computed in
the casadi function) or of the full 12 x 12 matrices; and ``batch_linearize`` with its
defaults (8 Newton steps, full A and B) + eigenvalues of the full matrices.

Times are medians of 3 runs, wall clock and CPU (``time.process_time``, all threads).
Run: ``python -m experiments.benchmarks.lever4_map`` (prints points/s, ratios to the
baseline and peak memory). Target: >= 20 000 points/s on 2 cores.
"""

from __future__ import annotations

import resource
import statistics
import time
from collections.abc import Callable

import numpy as np

from plant.batch import batch_linearize
from plant.grid import param_grid
from plant.lever4 import four_magnet_lever_model
from plant.linearize import linear_matrices
from plant.operating_point import find_steady_state
from plant.pattern_map import pattern_map
from plant.presets import preset
from plant.units import kmh_to_ms


def _timed(fn: Callable[[], object], repeat: int = 3) -> tuple[float, float]:
    """Median (wall, CPU) seconds of ``repeat`` calls."""
    wall, cpu = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return statistics.median(wall), statistics.median(cpu)


def main() -> None:
    """Run the benchmark and print the table."""
    base = preset("thesis-ch5-lever4").replace(v_eps=0.0)
    model = four_magnet_lever_model(base)
    speeds = kmh_to_ms(np.linspace(1.0, 100.0, 100))
    kappas = np.linspace(0.0, 1.0, 100)
    axes = {"kappa": kappas, "v": speeds}
    n = speeds.size * kappas.size

    # baseline: pointwise on a 200-point sample
    sample = [(float(v), float(k)) for v in speeds[::10] for k in kappas[::5]]

    def pointwise():
        for v, k in sample:
            op = find_steady_state(model, base.replace(v=v, kappa=k))
            np.linalg.eigvals(linear_matrices(model, op).A)

    pointwise()
    w, c = _timed(pointwise, 1)
    rate_base, cpu_base = len(sample) / w, len(sample) / c
    print(f"baseline pointwise (find_steady_state + AD Jacobian + eigvals): "
          f"{rate_base:10.0f} points/s ({cpu_base:.0f} per CPU second)")
    ops = [find_steady_state(model, base.replace(v=v, kappa=k)) for v, k in sample]

    def lin_only():
        for op in ops:
            np.linalg.eigvals(linear_matrices(model, op).A)

    lin_only()
    t_lin = _timed(lin_only, 3)[0] / len(ops)
    print(f"pointwise linearisation + eigvals at a known steady state: "
          f"{t_lin * 1e6:8.1f} us per point")

    t0 = time.perf_counter()
    for method in ("blocks", "full"):  # compile (or load from the disk cache) once
        pattern_map(model, base, {"kappa": kappas[:2], "v": speeds[:2]}, method=method,
                    jit=True)
    t_compile = time.perf_counter() - t0
    rows = []
    for label, jit in (("casadi VM", False), ("jit C", True)):
        for th in (1, 2):
            for method in ("blocks", "full"):
                def run(jit=jit, th=th, method=method):
                    return pattern_map(model, base, axes, method=method, jit=jit, threads=th)
                pm = run()
                w, c = _timed(run)
                rows.append((f"{label}, {th} thread(s), {method} eigvals", n / w, n / c,
                             float(np.nanmax(pm.residual))))
    grid = param_grid(base, axes)

    def generic():
        return batch_linearize(model, grid.P, grid=grid, fallback=False).eigenvalues()

    generic()
    w, c = _timed(generic)
    rows.append(("batch_linearize defaults + full eigvals", n / w, n / c, float("nan")))
    print(f"(jit compile of two functions: {t_compile:.1f} s, once per function and machine)")
    print(f"{'100 x 100 speed x kappa map':44s} {'points/s':>9s} {'x base':>7s} "
          f"{'CPU pts/s':>9s} {'x base':>7s} {'max res':>8s}")
    for name, rate, cpu_rate, res in rows:
        print(f"{name:44s} {rate:9.0f} {rate / rate_base:7.1f} {cpu_rate:9.0f} "
              f"{cpu_rate / cpu_base:7.1f} {res:8.1e}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory (max RSS): {peak:.0f} MB")
    best = max(r for _, r, _, _ in rows)
    print(f"target >= 20000 points/s on 2 cores: {'met' if best >= 20000 else 'NOT met'} "
          f"(best {best:.0f})")


if __name__ == "__main__":
    main()
