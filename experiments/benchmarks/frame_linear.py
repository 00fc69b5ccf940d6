"""Speed of the four-magnet frame's linearisation, labelled eigenvalues and stability map.

Run ``python -m experiments.benchmarks.frame_linear [--grid 20x12] [--designs ...]`` from
the repository root. Two figures, each against the path before (casadi's virtual
machine: the AD Jacobian ``model.jacobians`` and the mapped ``f_and_dfdx`` of the
batched Newton), measured in the same run, CPU time (``time.process_time``), median of 3:

1. **linearisation + labelled eigenvalues** at steady states of the original design
   (speeds ``--speeds-kmh``): ``frame_modes(model, op)`` (exact Jacobian through the
   model's local form, compiled; ``scipy.linalg.eig``; labels) against
   ``model.jacobians`` + the same eigen-decomposition and labels. Accuracy: the largest
   difference of the system matrices relative to their largest entry, of the eigenvalues
   below 60 Hz relative to their modulus, and whether every label agrees.
2. **speed–e_z stability map** (``stability_map(..., labels=())``, 72 → 2 km/h ×
   0–1 mm, every design in ``--designs``): CPU ms per point (median of 3); the baseline
   is the same map with the evaluator switched off (``--baseline-reps``, default 1: it
   is slow). Accuracy: the largest difference of max Re λ and
   whether the converged points agree.

Prints the machine load (``os.getloadavg``) beside the numbers; ``--json PATH`` writes them.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
import scipy.linalg as sla

import plant.frame.stability_map as smap
from plant.atomic_io import atomic_target
from plant.evaluator import evaluator
from plant.frame.linear_modes import F_MAX_LABEL, frame_modes, label_eigen
from plant.frame.model import frame_model
from plant.frame.steady import frame_steady_state
from plant.presets import preset
from plant.units import kmh_to_ms


def _cpu_per_call(fn, reps: int) -> float:
    """Median over 3 of the CPU seconds per call (``reps`` calls each)."""
    out = []
    for _ in range(3):
        c0 = time.process_time()
        for _ in range(reps):
            fn()
        out.append((time.process_time() - c0) / reps)
    return float(np.median(out))


def _vm_modes(model, op):
    A = np.asarray(model.jacobians(op.x, op.u, op.p)[0])
    lam, V = sla.eig(A)
    return A, label_eigen(model, A, lam, V, F_MAX_LABEL)


def linearisation(model, params, speeds_kmh, reps: int) -> dict:
    """Figure 1 (see the module docstring)."""
    rows = []
    x = None
    for v in speeds_kmh:  # continuation from the previous speed
        op = frame_steady_state(model, params.replace(v=kmh_to_ms(v)), x0=x)
        x = op.x
        fast = _cpu_per_call(lambda op=op: frame_modes(model, op), reps)
        base = _cpu_per_call(lambda op=op: _vm_modes(model, op), reps)
        A_vm, m_vm = _vm_modes(model, op)
        A = evaluator(model).jac(op.x, op.u, op.p)[0]
        m_new = frame_modes(model, op)
        lam_vm = np.array([complex(m.re, m.im) for m in m_vm if m.label not in ("other",)])
        lam_new = np.array([complex(m.re, m.im) for m in m_new if m.label not in ("other",)])
        rows.append({
            "v_kmh": v, "fast_ms": 1e3 * fast, "baseline_ms": 1e3 * base,
            "ratio": base / fast,
            "A_rel_err": float(np.abs(A - A_vm).max() / np.abs(A_vm).max()),
            "eig_rel_err": float(np.max(np.abs(np.sort_complex(lam_new)
                                               - np.sort_complex(lam_vm))
                                        / np.maximum(np.abs(np.sort_complex(lam_vm)), 1.0))),
            "labels_equal": [m.label for m in m_new] == [m.label for m in m_vm],
        })
    return {"points": rows, "fast_ms_median": float(np.median([r["fast_ms"] for r in rows])),
            "baseline_ms_median": float(np.median([r["baseline_ms"] for r in rows]))}


def stability_maps(params, designs, n_v: int, n_e: int, baseline_reps: int = 1) -> dict:
    """Figure 2 (see the module docstring)."""
    speeds = kmh_to_ms(np.linspace(72, 2, n_v))
    ezs = np.linspace(0.0, 1.0e-3, n_e)
    models = {d: frame_model(d, params) for d in designs}
    for mm in models.values():  # compile outside the clock
        evaluator(mm)
    out: dict = {"grid": [n_v, n_e], "designs": list(designs)}
    results: dict = {}
    for label, use in (("fast", True), ("baseline", False)):
        cpus = []
        for _ in range(3 if use else baseline_reps):
            c0 = time.process_time()
            res = {}
            for d, mm in models.items():
                if not use:
                    smap.evaluator = lambda model: None  # type: ignore[assignment]
                try:
                    res[d] = smap.stability_map(mm, params, speeds, ezs, labels=())
                finally:
                    smap.evaluator = evaluator
            cpus.append(time.process_time() - c0)
        results[label] = res
        pts = len(models) * n_v * n_e
        out[label] = {"cpu_s": cpus, "ms_per_point": 1e3 * float(np.median(cpus)) / pts}
    out["ratio"] = out["baseline"]["ms_per_point"] / out["fast"]["ms_per_point"]
    dev, agree = 0.0, True
    for d in designs:
        a, b = results["fast"][d], results["baseline"][d]
        agree &= bool(np.array_equal(a["converged"], b["converged"]))
        ok = a["converged"] & b["converged"]
        if ok.any():
            dev = max(dev, float(np.nanmax(np.abs(a["max_re"][ok] - b["max_re"][ok]))))
    out["max_re_abs_dev"] = dev
    out["converged_equal"] = agree
    return out


def main(argv: list[str] | None = None) -> dict:
    """Run both figures and print them."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grid", default="60x40", help="map size N_SPEEDS x N_EZ")
    ap.add_argument("--designs", default="original,d1,d2,d3")
    ap.add_argument("--speeds-kmh", default="40,30,25,20")
    ap.add_argument("--reps", type=int, default=30)
    ap.add_argument("--baseline-reps", type=int, default=1,
                    help="repetitions of the (slow) VM map (median of these)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    p = preset("thesis-ch5-frame")
    n_v, n_e = (int(s) for s in args.grid.lower().split("x"))
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    m = frame_model("original", p)
    evaluator(m)
    compile_s = time.perf_counter() - t0
    lin = linearisation(m, p, [float(s) for s in args.speeds_kmh.split(",")], args.reps)
    maps = stability_maps(p, args.designs.split(","), n_v, n_e, args.baseline_reps)
    out = {"load_start": load0, "load_end": os.getloadavg()[0],
           "model_and_compile_s": compile_s, "linearisation": lin, "map": maps}
    print(f"load average {load0:.1f} (start) / {out['load_end']:.1f} (end) on "
          f"{os.cpu_count()} cores; model build + compile {compile_s:.1f} s wall")
    for r in lin["points"]:
        print(f"lin+eig {r['v_kmh']:5.1f} km/h: {r['fast_ms']:.2f} ms CPU vs "
              f"{r['baseline_ms']:.2f} (VM Jacobian) = {r['ratio']:.1f}x; A rel err "
              f"{r['A_rel_err']:.1e}, eig rel err {r['eig_rel_err']:.1e}, labels equal "
              f"{r['labels_equal']}")
    print(f"map {n_v}x{n_e} x {len(maps['designs'])} designs: "
          f"{maps['fast']['ms_per_point']:.2f} ms CPU/point vs "
          f"{maps['baseline']['ms_per_point']:.2f} (VM) = {maps['ratio']:.1f}x; "
          f"max Re dev {maps['max_re_abs_dev']:.1e} 1/s, converged equal "
          f"{maps['converged_equal']}")
    if args.json:
        with atomic_target(args.json) as tmp:
            with open(tmp, "w") as fh:
                json.dump(out, fh, indent=1, default=float)
    return out


if __name__ == "__main__":
    main()
