"""Chapter 4.3 in the time domain, and beyond: Figs. 4.5-4.7, 4.10-4.13, bifurcation
diagrams, single and double (series vs parallel) braking manoeuvres.

Run alone: ``python experiments/ch4_timedomain/run.py [--out DIR] [--quick]`` (default
output ``out/ch4_timedomain``). Writes PNGs, CSV/NPZ time histories and
``summary.json`` with every number quoted in docs/timedomain.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

try:
    import plant  # noqa: F401
except ImportError:  # running from a clean clone without installation
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from mtbctl.report.timedomain_plots import (
    plot_bifurcation,
    plot_braking,
    plot_energy_bars,
    plot_phase_portrait,
    plot_time_history,
)
from plant.atomic_io import atomic_write_json
from plant.energy import energy_balance
from plant.hopf import hopf_analysis
from plant.limit_cycle import find_limit_cycle
from plant.models import get_model
from plant.params import BrakeParams
from plant.scenarios import (
    Scenario,
    critical_speed,
    run_braking,
    vibration_onset_speed,
)
from plant.units import kmh_to_ms


def main(argv: list[str] | None = None) -> dict:
    """Run every study; return the summary dict."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/ch4_timedomain"))
    ap.add_argument("--quick", action="store_true", help="fewer branch points")
    args = ap.parse_args(argv)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    p = BrakeParams()
    summary: dict = {}
    t0 = time.perf_counter()

    # Figs. 4.5-4.7: run from rest, voltage step at 0.3 s, limit cycle.
    for name in ("single", "double-series", "double-parallel"):
        m = get_model(name, p)
        lc, res = find_limit_cycle(m, p, t_end=10.0)
        tag = name.replace("-", "_")
        res.save_npz(out / f"fig4_5_{tag}.npz")
        plot_time_history(res, out / f"fig4_5_{tag}.png",
                          title=f"{name}: voltage step at 0.3 s (Fig. 4.5)")
        names = [n for n in ("alpha", "phi", "F_R", "F_Ay", "F_B", "alpha_A", "phi_A",
                             "F_R_A", "F_Ay_A", "F_B_A") if n in res.columns]
        plot_time_history(res, out / f"fig4_6_{tag}.png", names=names, t_window=(1.0, 1.2),
                          title=f"{name}: growing amplitudes (Fig. 4.6)")
        plot_phase_portrait(lc, out / f"fig4_7_{tag}.png", res)
        eb = energy_balance(m, p, lc)
        plot_energy_bars(eb, out / f"fig4_10_13_{tag}.png")
        summary[name] = {"limit_cycle": lc.summary(), "energy": eb.summary()}
        print(f"{name}: {lc.frequency:.3f} Hz, amplitude alpha "
              f"{lc.amplitude[m.state_names[0]]:.5g} rad, stable {lc.stable}, "
              f"energy residual {max(eb.relative_residuals().values()):.1e}")

    # Bifurcation diagrams: C_rot (single, double series) and speed (single, fit (2.3)).
    n_branch = 6 if args.quick else 14
    studies = [("single", p, "C_rot", 0.9, 2.0, 1.0),
               ("double-series", p, "C_rot", 0.9, 3.0, 1.0),
               ("single", p.replace(friction_law="fit"), "v", kmh_to_ms(2.0),
                kmh_to_ms(60.0), kmh_to_ms(5.0))]
    summary["hopf"] = []
    for name, pp, par, lo, hi, to in studies:
        m = get_model(name, pp)
        hr = hopf_analysis(m, pp, par, lo, hi, n_branch=n_branch, branch_to=to)
        plot_bifurcation(hr, out / f"bifurcation_{name.replace('-', '_')}_{par}.png")
        summary["hopf"].append(hr.summary())
        for pt in hr.points:
            print(f"Hopf {name} along {par}: {pt.value:.6g} ({pt.type}, "
                  f"l1 = {pt.lyapunov_coefficient:.3g}, {pt.frequency_hz:.2f} Hz)")

    # Braking manoeuvres: single, double series vs parallel, mean mu.
    # 1 m/s^2: slow enough for a quasi-static read-off, fast enough that the decaying
    # activation transient stays above the integration noise until the critical speed.
    sc = Scenario(v0=kmh_to_ms(60.0), decel=1.0)
    summary["braking"] = {}
    for name in ("single", "double-series", "double-parallel"):
        br = run_braking(name, p, sc)
        cs = critical_speed(name, p, "mean")
        br.sim.save_npz(out / f"braking_{name.replace('-', '_')}.npz")
        plot_braking(br, out / f"braking_{name.replace('-', '_')}.png")
        if name != "single":  # the asymmetric mode cancels in the total F_B
            asym = br.sim["alpha_A"] - br.sim["alpha_B"]
            onset = vibration_onset_speed(br.sim, br.t_on, br.t_off, signal=asym)
            plot_braking(br, out / f"braking_{name.replace('-', '_')}_F_B_A.png",
                         signal="F_B_A")
        else:
            onset = vibration_onset_speed(br.sim, br.t_on, br.t_off)
        summary["braking"][name] = {**br.summary(), "critical_speed_kmh": cs["critical_kmh"],
                                    "onset_speed_kmh_from_simulation": onset}
        print(f"braking {name}: critical speed {cs['critical_kmh']:.2f} km/h (linear), "
              f"onset in simulation {onset:.1f} km/h, F_B,eq {br.metrics['F_B_eq']:.0f} N")
    summary["wall_s"] = time.perf_counter() - t0
    atomic_write_json(out / "summary.json", summary)
    print(f"wrote {out} in {summary['wall_s']:.1f} s")
    return summary


if __name__ == "__main__":
    main()
