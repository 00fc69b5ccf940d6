"""Benchmark: linearisation + eigenvalues of the four-magnet lever model per point.

Baseline (measured in the same run): the pointwise path every analysis uses,
``find_steady_state`` (damped Newton, compiled casadi functions) + ``linear_matrices``
(AD Jacobian) + ``numpy.linalg.eigvals`` per point. Compared with the vectorised path of
:mod:`plant.lever4_map` on a 100 x 100 speed x kappa map (thesis-ch5-lever4,
1-100 km/h, kappa 0-1): unrolled Newton + AD Jacobian mapped over columns (casadi
virtual machine, and compiled to C with ``jit``), 1 and 2 threads, and eigenvalues of the
per-pattern 3 x 3 blocks or of the full 12 x 12 matrices.

Run: ``python experiments/benchmarks/lever4_map.py`` (prints points/s, ratios to the
baseline and peak memory). Target: >= 20 000 points/s on 2 cores.
"""

from __future__ import annotations

import resource
import time
import warnings

import numpy as np

from plant.lever4 import four_magnet_lever_model
from plant.lever4_map import BatchLinearizer, pattern_map
from plant.linearize import linear_matrices
from plant.operating_point import find_steady_state
from plant.presets import preset
from plant.units import kmh_to_ms

warnings.simplefilter("ignore", FutureWarning)


def _timed(fn, repeat: int = 3) -> float:
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    """Run the benchmark and print the table."""
    base = preset("thesis-ch5-lever4").replace(v_eps=0.0)
    model = four_magnet_lever_model(base)
    speeds = kmh_to_ms(np.linspace(1.0, 100.0, 100))
    kappas = np.linspace(0.0, 1.0, 100)
    n = speeds.size * kappas.size

    # baseline: pointwise on a 200-point sample
    sample = [(float(v), float(k)) for v in speeds[::10] for k in kappas[::5]]

    def pointwise():
        for v, k in sample:
            op = find_steady_state(model, base.replace(v=v, kappa=k))
            np.linalg.eigvals(linear_matrices(model, op).A)

    pointwise()
    t_base = _timed(pointwise, 1) / len(sample)
    rate_base = 1.0 / t_base
    print(f"baseline pointwise (find_steady_state + AD Jacobian + eigvals): "
          f"{rate_base:10.0f} points/s")
    ops = [find_steady_state(model, base.replace(v=v, kappa=k)) for v, k in sample]

    def lin_only():
        for op in ops:
            np.linalg.eigvals(linear_matrices(model, op).A)

    lin_only()
    t_lin = _timed(lin_only, 3) / len(ops)
    print(f"pointwise linearisation + eigvals at a known steady state: "
          f"{t_lin * 1e6:8.1f} us per point")

    rows = []
    t0 = time.perf_counter()
    lin_jit = {th: BatchLinearizer(model, jit=True, threads=th) for th in (1, 2)}
    pats = model.info["sign_patterns"]
    lin_jit_b = {th: BatchLinearizer(model, jit=True, threads=th, patterns=pats, full=False)
                 for th in (1, 2)}
    t_compile = time.perf_counter() - t0
    lin_vm = {th: BatchLinearizer(model, jit=False, threads=th) for th in (1, 2)}
    for label, lins in (("casadi VM", lin_vm), ("jit C", lin_jit),
                        ("jit C, blocks in casadi", lin_jit_b)):
        for th, lin in lins.items():
            for method in (("blocks",) if not lin.full else ("blocks", "full")):
                def run(lin=lin, method=method):
                    return pattern_map(lin, base, method=method, kappa=kappas, v=speeds)
                pm = run()
                dt = _timed(run, 5)
                rows.append((f"{label}, {th} thread(s), {method} eigvals", n / dt,
                             float(np.nanmax(pm.residual))))
    # the generic batch path of plant.batch (stability work), same grid
    from plant.batch import batch_linearize
    from plant.lever4_map import param_matrix

    P_grid = param_matrix(base, **{k: g.ravel() for k, g in zip(
        ("kappa", "v"), np.meshgrid(kappas, speeds, indexing="ij"), strict=True)})

    def generic():
        r = batch_linearize(model, P_grid, base.u_src, fallback=False)
        return r.eigenvalues()

    generic()
    rows.append(("plant.batch.batch_linearize + full eigvals (generic)",
                 n / _timed(generic, 3), float("nan")))
    print(f"(jit compile of four functions: {t_compile:.1f} s, once per function and process)")
    print(f"{'100 x 100 speed x kappa map':56s} {'points/s':>10s} {'x baseline':>10s} "
          f"{'max residual':>12s}")
    for name, rate, res in rows:
        print(f"{name:56s} {rate:10.0f} {rate / rate_base:10.1f} {res:12.2e}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory (max RSS): {peak:.0f} MB")
    best = max(r for _, r, _ in rows)
    print(f"target >= 20000 points/s on 2 cores: {'met' if best >= 20000 else 'NOT met'} "
          f"(best {best:.0f})")


if __name__ == "__main__":
    main()
