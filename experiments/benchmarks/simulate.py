"""Benchmark: plant.simulate against scipy with a hand-written plain-Python baseline.

Cases:

1. 10 s of the Table 4.1 single model from rest, voltage step at 0.3 s (Fig. 4.5).
2. A double-series braking manoeuvre: 60 km/h -> standstill at 1 m/s^2, mean mu (2.3),
   brake on at 0.3 s, off below 10 km/h, v_eps = 0.05 m/s.

Ours: :func:`plant.simulate.simulate` / :func:`plant.scenarios.run_braking` (casadi
CVODES on the symbolic model, wall time including integrator construction and the
evaluation of all 21-40 outputs). Baseline: ``scipy.integrate.solve_ivp`` with a
hand-written right-hand side (written here only, as the baseline; checked against the
casadi model at random points) — for the single model in plain Python floats (``math``,
no numpy inside the function: ~4 µs per call instead of ~45 µs for the numpy version),
for the double model in numpy —, no Jacobian, integrated piecewise between the schedule
breakpoints, with DOP853 and LSODA (``--all-methods`` adds RK45 and BDF) at several
tolerances; the fastest method's time is interpolated (log-log) to the error of our
run against a tight-tolerance reference ("equal accuracy"). Every timing is CPU time
(``time.process_time``), the median of 3 runs; the machine load is printed. Errors
are max |x - x_ref| over the run, scaled by each state's range. Run:
``python experiments/benchmarks/simulate.py [--integrators] [--all-methods]``
(``--integrators`` adds the CVODES / IDAS / scipy comparison behind the integrator
choice documented in plant/simulate.py).
"""

from __future__ import annotations

import itertools
import math
import os
import resource
import time

import numpy as np
from scipy.integrate import solve_ivp

from plant.models import get_model
from plant.params import BrakeParams
from plant.scenarios import Scenario, run_braking, scenario_params
from plant.schedules import step
from plant.simulate import simulate
from plant.symbolic import pack_params
from plant.units import KMH, kmh_to_ms


class NumpyLever:
    """Hand-written numpy right-hand side of the single / double-series lever models
    (baseline only; the project's one definition is plant.lever)."""

    def __init__(self, p: BrakeParams, n: int, law: str):
        self.n, self.law = n, law
        self.I = p.m_MG * p.a**2
        c = p.C_rot * p.c_rot0
        w0 = np.sqrt(c / self.I)
        d = 2 * w0 * p.D if p.damping_convention == "printed" else 2 * self.I * w0 * p.D
        if n == 1:
            self.K, self.Dm = np.array([[c]]), np.array([[d]])
        else:
            b2 = p.b**2
            cx, dx = p.c_x_eff, p.d_x_eff
            self.K = np.array([[c / 2 + b2 * cx, c / 2 - b2 * cx],
                               [c / 2 - b2 * cx, c / 2 + b2 * cx]])
            self.Dm = np.array([[d / 2 + b2 * dx, d / 2 - b2 * dx],
                                [d / 2 - b2 * dx, d / 2 + b2 * dx]])
        self.p = p
        self.k_level = {"high": 1.2, "mean": 1.0, "low": 0.833}[p.mu_level]

    def mu(self, v_abs, v_ref):
        p = self.p
        if self.law == "linear":
            return p.mu_G + p.k_mu * (v_abs - v_ref)
        return self.k_level / (0.08 * (10.0 + v_abs / KMH) + 2.0)

    def rhs(self, x, u, v):
        p, n = self.p, self.n
        al, om, ph = x[0::3], x[1::3], x[2::3]
        y = p.l * al
        root = np.sqrt(p.b_hyp**2 + y**2)
        s = p.a_hyp * root / p.b_hyp + 2 * p.z0 + p.a_hyp0
        Rm = p.R_m0 + s / (p.mu0 * p.A)
        F_Ay = ph**2 / (2 * p.mu0 * p.A) * p.a_hyp * y / (p.b_hyp * root)
        F_N = ph**2 / (p.mu0 * p.A) + p.F_cyl
        # one loop of n coils in series: n u = n R i + N sum(phidot)
        i = (n * u + p.N * np.sum(Rm * ph) / p.G) / (n * p.R_el + n * p.N**2 / p.G)
        phd = (p.N * i - Rm * ph) / p.G
        vx = v - p.a * om
        vabs = np.sqrt(vx**2 + p.v_eps**2)
        F_R = self.mu(vabs, v) * F_N * vx / vabs
        tau = p.a * F_R - p.l * F_Ay
        ald = (tau - self.Dm @ om - self.K @ al) / self.I
        out = np.empty(3 * n)
        out[0::3], out[1::3], out[2::3] = om, ald, phd
        return out


class FloatSingle:
    """The single lever model's right-hand side in plain Python floats (baseline only;
    the project's one definition is plant.lever), linear friction law."""

    def __init__(self, p: BrakeParams):
        self.p = p
        self.I = p.m_MG * p.a**2
        self.c = p.C_rot * p.c_rot0
        w0 = math.sqrt(self.c / self.I)
        self.d = 2 * w0 * p.D if p.damping_convention == "printed" else 2 * self.I * w0 * p.D
        self.k_mA = 1.0 / (p.mu0 * p.A)

    def rhs(self, al, om, ph, u):
        p = self.p
        y = p.l * al
        root = math.sqrt(p.b_hyp * p.b_hyp + y * y)
        s = p.a_hyp * root / p.b_hyp + 2 * p.z0 + p.a_hyp0
        Rm = p.R_m0 + s * self.k_mA
        F_Ay = ph * ph * 0.5 * self.k_mA * p.a_hyp * y / (p.b_hyp * root)
        F_N = ph * ph * self.k_mA + p.F_cyl
        i = (u + p.N * Rm * ph / p.G) / (p.R_el + p.N * p.N / p.G)
        phd = (p.N * i - Rm * ph) / p.G
        vx = p.v - p.a * om
        vabs = math.sqrt(vx * vx + p.v_eps * p.v_eps)
        mu = p.mu_G + p.k_mu * (vabs - p.v)
        F_R = mu * F_N * vx / vabs
        tau = p.a * F_R - p.l * F_Ay
        return om, (tau - self.d * om - self.c * al) / self.I, phd


METHODS = ["DOP853", "LSODA"]
"""Baseline methods; ``--all-methods`` adds RK45 and BDF."""
REPEATS = 3
"""Each timing is the median CPU time of this many runs (the machine is shared)."""


def _baseline(fun, edges, x0, t_eval, rtol):
    best = None
    for method in METHODS:
        cpus = []
        for _ in range(REPEATS):
            out = _baseline_once(fun, edges, x0, t_eval, rtol, method)
            if out is None:
                break
            cpus.append(out[0])
        if len(cpus) == REPEATS and (best is None or np.median(cpus) < best[1]):
            best = (method, float(np.median(cpus)), out[1])
    return best


def _baseline_once(fun, edges, x0, t_eval, rtol, method):
    """One piecewise solve_ivp run: (CPU s, states at t_eval) or None on failure."""
    t0 = time.process_time()
    xs, x = [], np.asarray(x0, float)
    for a, b in itertools.pairwise(edges):
        te = t_eval[(t_eval >= a) & (t_eval < b)] if b < edges[-1] else \
            t_eval[(t_eval >= a) & (t_eval <= b)]
        sol = solve_ivp(fun, (a, b), x, method=method, t_eval=te, rtol=rtol,
                        atol=rtol * 1e-2, dense_output=False)
        if not sol.success:
            return None
        end = solve_ivp(fun, (a, b), x, method=method, rtol=rtol, atol=rtol * 1e-2,
                        t_eval=[b]) if te.size == 0 or te[-1] < b else sol
        xs.append(sol.y.T)
        x = end.y[:, -1]
    return time.process_time() - t0, np.vstack(xs)


def _err(x, ref):
    return float(np.max(np.abs(x - ref).max(axis=0) / np.ptp(ref, axis=0)))


def case_single():
    p = BrakeParams()
    m = get_model("single", p)
    nl = NumpyLever(p, 1, "linear")
    pk = pack_params(p)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.normal(size=3) * [0.02, 3.0, 0.005]
        u = 100.0
        np.testing.assert_allclose(nl.rhs(x, u, p.v), m.rhs(x, u, pk), rtol=1e-9,
                                   atol=1e-9)
    T, dt = 10.0, 5e-4
    sched = step(0.3, 0.0, 100.0)
    kw = dict(inputs={"u_src": sched}, dt_out=dt)
    ref = simulate(m, p, T, rtol=1e-12, atol=1e-14, **kw)

    def ours(rtol):
        ws, wa = [], []
        for _ in range(REPEATS):
            t0 = time.process_time()
            r = simulate(m, p, T, rtol=rtol, atol=rtol * 1e-2, **kw)
            ws.append(time.process_time() - t0)
            _ = r.y  # all 21 outputs
            wa.append(time.process_time() - t0)
        return float(np.median(ws)), float(np.median(wa)), _err(r.x, ref.x)

    fl = FloatSingle(p)
    for _ in range(5):
        x = rng.normal(size=3) * [0.02, 3.0, 0.005]
        np.testing.assert_allclose(fl.rhs(*x, 100.0), m.rhs(x, 100.0, pk), rtol=1e-9,
                                   atol=1e-9)
    t_step = 0.3

    def fun(t, x):
        return fl.rhs(x[0], x[1], x[2], 100.0 if t >= t_step else 0.0)

    def ours_rk4(h):
        simulate(m, p, 0.01, method="rk4", h=h, **kw)  # compile outside the clock
        ws, wa = [], []
        for _ in range(REPEATS):
            t0 = time.process_time()
            r = simulate(m, p, T, method="rk4", h=h, **kw)
            ws.append(time.process_time() - t0)
            _ = r.y  # all 21 outputs
            wa.append(time.process_time() - t0)
        return float(np.median(ws)), float(np.median(wa)), _err(r.x, ref.x)

    return _compare("single, 10 s, step at 0.3 s", T, ours,
                    lambda rtol: _baseline(fun, [0.0, 0.3, T], np.zeros(3), ref.t, rtol),
                    ref.x, fixed=ours_rk4)


def case_braking():
    base = BrakeParams()
    sc = Scenario(v0=kmh_to_ms(60.0), decel=1.0)
    ref = run_braking("double-series", base, Scenario(v0=sc.v0, decel=sc.decel,
                                                              rtol=1e-12))

    def ours(rtol):
        sc_r = Scenario(v0=sc.v0, decel=sc.decel, rtol=rtol)
        ws = []
        for _ in range(REPEATS):
            t0 = time.process_time()
            r = run_braking("double-series", base, sc_r)  # outputs used and metrics
            ws.append(time.process_time() - t0)
        w = float(np.median(ws))
        return w, w, _err(r.sim.x, ref.sim.x)

    p = scenario_params(base, sc)
    nl = NumpyLever(p, 2, "fit")
    m = get_model("double-series", p)
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.normal(size=6) * np.tile([0.02, 3.0, 0.005], 2)
        np.testing.assert_allclose(nl.rhs(x, 100.0, 5.0), m.rhs(x, 100.0, np.r_[
            pack_params(p.replace(v=5.0))]), rtol=1e-9, atol=1e-9)
    prof = sc.speed_profile()
    t_off = sc.off_time()
    T = sc.end_time()

    def u(t):
        return 100.0 if sc.t_on <= t < t_off else 0.0

    def fun(t, x):
        return nl.rhs(x, u(t), float(prof(t)))

    edges = [0.0, sc.t_on, t_off, prof.times[-1], T]
    edges = sorted(e for e in set(edges) if e <= T)
    x0 = ref.sim.x[0]
    return _compare("double-series braking 60 km/h -> 10 km/h off", T, ours,
                    lambda rtol: _baseline(fun, edges, x0, ref.sim.t, rtol), ref.sim.x,
                    label="incl. F_B, metrics and speed windows")


def _interp_wall(rows, err):
    """Baseline wall time at error ``err`` by log-log interpolation of its work-precision
    points (extrapolated from the two nearest points outside their range)."""
    pts = sorted((e, w) for _, _, w, e in rows)
    le = np.log([e for e, _ in pts])
    lw = np.log([w for _, w in pts])
    k = int(np.clip(np.searchsorted(le, np.log(err)), 1, len(pts) - 1))
    slope = (lw[k] - lw[k - 1]) / (le[k] - le[k - 1]) if le[k] != le[k - 1] else 0.0
    return float(np.exp(lw[k - 1] + slope * (np.log(err) - le[k - 1])))


def _compare(name, T, ours, run_baseline, ref_x, label="with all outputs", fixed=None):
    rows = []
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        method, wall, x = run_baseline(rtol)
        rows.append((rtol, method, wall, _err(x, ref_x)))
    print(f"\n== {name} (load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores) ==")
    for rtol, method, wall, e in rows:
        print(f"  baseline rtol {rtol:.0e}: fastest {method:6s} {T / wall:8.2f} sim-s per "
              f"CPU-s (CPU {wall:.2f} s, error {e:.2e})")
    ratios = []
    for rtol in (1e-7, 1e-8, 1e-9):
        w_states, w_all, e = ours(rtol)
        wb = _interp_wall(rows, e)
        ratios.append((rtol, wb / w_states, wb / w_all))
        print(f"  ours CVODES rtol {rtol:.0e}: {T / w_states:8.1f} sim-s per CPU-s states "
              f"only, {T / w_all:8.1f} {label} (error {e:.2e}); baseline at that error "
              f"{T / wb:6.2f} sim-s per CPU-s -> {wb / w_states:.1f}x / {wb / w_all:.1f}x")
    r = ratios[1][2]
    print(f"speed-up at equal accuracy (ours rtol 1e-8, {label}): {r:.1f}x "
          f"{'(target >= 10x met)' if r >= 10 else '(below the 10x target)'}")
    if fixed is not None:  # compiled fixed-step RK4 (plant.fixed_step, one C loop)
        best = 0.0
        for h in (2.5e-4, 1e-4, 5e-5):
            w_states, w_all, e = fixed(h)
            wb = _interp_wall(rows, e)
            best = max(best, wb / w_all)
            print(f"  ours compiled RK4 h {h:.1e}: {T / w_states:8.1f} sim-s per CPU-s states "
                  f"only, {T / w_all:8.1f} {label} (error {e:.2e}); baseline at that error "
                  f"{T / wb:6.2f} sim-s per CPU-s -> {wb / w_states:.1f}x / {wb / w_all:.1f}x")
        print(f"speed-up at equal accuracy (compiled RK4, best h, {label}): {best:.1f}x "
              f"{'(target >= 10x met)' if best >= 10 else '(below the 10x target)'}")
        r = max(r, best)
    return r


def integrator_choice() -> None:
    """The measurement behind the integrator choice in plant/simulate.py: the same model
    (casadi f and exact Jacobian for all) through CVODES, IDAS and scipy LSODA/BDF/Radau."""
    p = BrakeParams()
    m = get_model("single", p)
    kw = dict(inputs={"u_src": step(0.3, 0.0, 100.0)}, dt_out=5e-4, rtol=1e-8, atol=1e-10)
    print("\n== integrator choice: single model, 10 s, rtol 1e-8, atol 1e-10 ==")
    for method in ("cvodes", "idas", "LSODA", "BDF", "Radau"):
        t0 = time.perf_counter()
        r = simulate(m, p, 10.0, method=method, **kw)
        wall = time.perf_counter() - t0
        amp = 0.5 * np.ptp(r["alpha"][r.t >= 9.0])
        print(f"  {method:6s} wall {wall:7.3f} s   half p-p alpha (9-10 s) {amp:.7f} rad")


def main() -> None:
    import sys

    if "--all-methods" in sys.argv:
        METHODS[:] = ["DOP853", "RK45", "LSODA", "BDF"]
    if "--integrators" in sys.argv:
        integrator_choice()
    r1 = case_single()
    r2 = case_braking()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\nratios: single {r1:.1f}x, braking {r2:.1f}x; peak RSS {peak:.0f} MiB")


if __name__ == "__main__":
    main()
