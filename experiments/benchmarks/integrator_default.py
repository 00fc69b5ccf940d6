"""The measurement behind ``Simulator(method="auto")``: compiled RK4 against CVODES.

Three open-loop runs, each integrated by CVODES at the default tolerances (rtol 1e-8,
atol 1e-10), by ``method="auto"`` (compiled RK4 at the default substep h = 1e-4 s with
the spectral-radius safeguard of :data:`plant.simulate.AUTO_RHO_H`; the run reports
what it chose) and by RK4 at h = 2.5e-4 s, against a CVODES reference at rtol 1e-12:

1. single model (Table 4.1), 10 s from rest, voltage step at 0.3 s (Fig. 4.5): into
   the limit cycle;
2. double-series braking manoeuvre 60 km/h -> 10 km/h at 1 m/s², mean mu (2.3), brake
   off below 10 km/h (``plant.scenarios.run_braking``);
3. four-magnet lever (preset ``thesis-ch5-lever4``), 3 s from rest, voltage on at
   0.1 s, at 15 km/h.

Error: max over the run of |x - x_ref| per state divided by the state's range over the
reference run (the phase error of a limit cycle shows up here). Time: CPU time
(``time.process_time``) of the whole run including its outputs, median of 3, after one
untimed run (compiles and builds the integrators). Run:
``python experiments/benchmarks/integrator_default.py [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np

from plant.models import get_model
from plant.params import BrakeParams
from plant.presets import preset
from plant.scenarios import Scenario, run_braking
from plant.schedules import step
from plant.simulate import simulate
from plant.units import kmh_to_ms

__all__ = ["main"]


def _err(x: np.ndarray, ref: np.ndarray) -> float:
    rng = np.ptp(ref, axis=0)
    rng = np.where(rng > 0, rng, 1.0)
    return float(np.max(np.abs(x - ref).max(axis=0) / rng))


def _cpu(fn, repeats: int = 3):
    fn()
    times, out = [], None
    for _ in range(repeats):
        t0 = time.process_time()
        out = fn()
        times.append(time.process_time() - t0)
    return statistics.median(times), out


def _single(kw):
    p = BrakeParams()
    m = get_model("single", p)
    res = simulate(m, p, 10.0, inputs={"u_src": step(0.3, 0.0, 100.0)}, dt_out=5e-4, **kw)
    _ = res.y
    return res.x, res.info


def _braking(kw):
    # the scenario's tolerance (its atol is rtol * 1e-3) and the row's method and h
    sc = Scenario(v0=kmh_to_ms(60.0), decel=1.0, rtol=kw.pop("rtol", 1e-8),
                  integrator=kw.pop("method", "auto"))
    if "h" in kw:  # the scenario has no substep field: the row's h through a wrapper
        from plant import scenarios

        orig = scenarios.Simulator

        def with_h(*a, **k):
            return orig(*a, **{**k, **kw})

        scenarios.Simulator = with_h
        try:
            r = run_braking("double-series", BrakeParams(), sc)
        finally:
            scenarios.Simulator = orig
    else:
        r = run_braking("double-series", BrakeParams(), sc)
    return r.sim.x, r.sim.info


def _lever(kw):
    p = preset("thesis-ch5-lever4").replace(v=kmh_to_ms(15.0))
    m = get_model("four-magnet-lever", p)
    u = {m.input_names[0]: step(0.1, 0.0, float(p.u_src))}
    res = simulate(m, p, 3.0, inputs=u, dt_out=5e-4, **kw)
    _ = res.y
    return res.x, res.info


CASES = {"single 10 s into the limit cycle": _single,
         "double-series braking 60 -> 10 km/h": _braking,
         "four-magnet lever 3 s at 15 km/h": _lever}

ROWS = {"CVODES rtol 1e-8 (old default)": {"method": "cvodes", "rtol": 1e-8},
        "auto (RK4 h 1e-4, safeguarded)": {"method": "auto", "rtol": 1e-8},
        "RK4 h 2.5e-4": {"method": "rk4", "h": 2.5e-4, "rtol": 1e-8}}


def main(argv: list[str] | None = None) -> dict:
    """Run the cases and print the table; returns the numbers."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON only")
    args = ap.parse_args(argv)
    out: dict = {"load_average_1min": os.getloadavg()[0], "cases": {}}
    for name, case in CASES.items():
        ref_x, _ = case({"method": "cvodes", "rtol": 1e-12, "atol": 1e-14}) \
            if case is not _braking else case({"method": "cvodes", "rtol": 1e-12})
        rows = {}
        for label, kw in ROWS.items():
            kw = dict(kw)
            if case is not _braking:
                kw["atol"] = kw["rtol"] * 1e-2
            cpu, (x, info) = _cpu(lambda kw=kw, case=case: case(dict(kw)))
            rows[label] = {"cpu_s": cpu, "error": _err(x, ref_x),
                           "method": info.get("method"), "auto": info.get("auto")}
        out["cases"][name] = rows
        if not args.json:
            print(f"\n== {name} ==")
            base = rows["CVODES rtol 1e-8 (old default)"]["cpu_s"]
            for label, r in rows.items():
                print(f"  {label:34s} CPU {r['cpu_s']:7.3f} s ({base / r['cpu_s']:5.1f}x "
                      f"CVODES)  error {r['error']:.2e}  [{r['method']}]")
    out["load_average_1min_end"] = os.getloadavg()[0]
    print(json.dumps(out, default=float))
    return out


if __name__ == "__main__":
    main()
