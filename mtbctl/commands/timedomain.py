"""Time-domain commands: ``simulate``, ``brake``, ``limitcycle``, ``energy``, ``hopf``.

Each takes the common options (``--model``, ``--preset``, ``--set``, ``--config``,
``--design``, ``--speed-kmh``, ``--mu-level``, ``--json``, ``--plot``, ``--out``) and
prints a rich table or stable JSON (keys documented in docs/timedomain.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.progress import Progress

from mtbctl.common import (
    ConfigOpt,
    DesignOpt,
    ForceOpt,
    JsonOpt,
    ModelOpt,
    MuLevelOpt,
    OutOpt,
    PlotOpt,
    PresetOpt,
    SetOpt,
    SpeedOpt,
    WideOpt,
    console,
    emit,
    err_console,
    resolve_params,
    resolve_plant,
)
from mtbctl.tables import Col, print_table
from mtbctl.validate import about, count, finite, input_file, interval, nonnegative, positive
from plant.atomic_io import atomic_write_json
from plant.energy import BALANCES, energy_balance
from plant.errors import ParameterError
from plant.hopf import hopf_analysis, with_param
from plant.limit_cycle import find_limit_cycle
from plant.scenarios import Scenario, critical_speed, run_braking
from plant.schedules import Schedule, step
from plant.simulate import simulate
from plant.units import kmh_to_ms
from plant.validation import check_memory
from plant.validity import validity_record

__all__ = ["register"]

TEndOpt = Annotated[float, typer.Option("--t-end", help="Simulated time (s).",
                                        callback=positive("s"))]
RtolOpt = Annotated[float, typer.Option("--rtol", help="Relative integration tolerance "
                                        "(of CVODES; --method auto runs the non-stiff "
                                        "open-loop cases with RK4 at 0.1 ms instead).",
                                        callback=finite("", 0.0, 0.1, lo_open=True))]


def _limit_cycle(model, params, t_end, rtol):
    with console.status("simulating from rest and converging the limit cycle ...") \
            if not console.is_dumb_terminal else _Null():
        return find_limit_cycle(model, params, t_end=t_end, rtol=rtol, atol=rtol * 1e-2)


class _Null:
    def __enter__(self):
        return self

    def __exit__(self, *a):
        return False


def _read_profile(path: Path) -> Schedule:
    """Speed profile from a CSV file with columns t (s), v (km/h)."""
    try:
        data = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
    except (OSError, ValueError) as exc:
        raise ParameterError(f"--profile {path}: cannot read a two-column CSV "
                             f"(t in s, v in km/h): {exc}") from None
    if data.shape[1] < 2:
        raise ParameterError(f"--profile {path}: expected columns t (s), v (km/h)")
    if not np.isfinite(data[:, :2]).all():
        row = int(np.flatnonzero(~np.isfinite(data[:, :2]).all(axis=1))[0])
        raise ParameterError(f"--profile {path}: row {row + 1} holds a non-finite value "
                             f"(nan or inf): {data[row, :2].tolist()}")
    if (data[:, 1] < 0).any():
        raise ParameterError(f"--profile {path}: speeds must be >= 0 km/h")
    if not (np.diff(data[:, 0]) > 0).all():
        raise ParameterError(f"--profile {path}: times must be strictly increasing")
    return Schedule(tuple(data[:, 0]), tuple(kmh_to_ms(data[:, 1])), kind="linear")


def register(app: typer.Typer) -> None:
    """Add the time-domain commands to ``app``."""

    @app.command("simulate")
    def simulate_cmd(
        model: ModelOpt = "single",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        design: DesignOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        t_end: TEndOpt = 10.0,
        step_time: Annotated[float, typer.Option(
            "--step-time", help="Time of the voltage step 0 -> u_src (s), Fig. 4.5.",
            callback=nonnegative("s"))] = 0.3,
        dt_out: Annotated[float, typer.Option("--dt-out", help="Output interval (s).",
                                              callback=positive("s"))] = 5e-4,
        rtol: RtolOpt = 1e-8,
        method: Annotated[str, typer.Option(
            "--method", help="auto (compiled RK4, h = 0.1 ms, where the model is not "
            "stiff, else CVODES), cvodes, idas, LSODA, BDF, Radau, rk4 or "
            "trapezoidal.")] = "auto",
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        out: OutOpt = None,
        force: ForceOpt = False,
        wide: WideOpt = False,
    ) -> None:
        """Integrate the model from rest with a voltage step (thesis Fig. 4.5)."""
        m, p = resolve_plant(model, preset, set_, config, design, speed_kmh, mu_level)
        check_memory(f"--t-end {t_end:g} / --dt-out {dt_out:g}", t_end / dt_out + 1.0,
                     8.0 * (m.n_states + len(m.output_names) + 1), "output samples")
        if step_time >= t_end:
            raise ParameterError(f"--step-time = {step_time:g} s must be before --t-end = "
                                 f"{t_end:g} s")
        x0 = np.zeros(m.n_states)
        if len(m.magnet_states) > 1:
            x0[m.magnet_states[0][0]], x0[m.magnet_states[1][0]] = 1e-4, -1e-4
        with about(("--method", method)):
            res = simulate(m, p, t_end, inputs={m.input_names[0]: step(step_time, 0.0,
                                                                       p.u_src)},
                           x0=x0, dt_out=dt_out, rtol=rtol, atol=rtol * 1e-2, method=method)
        last = res.window(max(res.t[0], t_end - 1.0))
        names = [*m.state_names, "F_B", *[n for n in ("F_R", "F_Ay", "i") if n in
                                          m.output_names]]
        data = {
            "model": m.name, "t_end_s": t_end, "n_samples": int(res.t.size),
            "final_state": dict(zip(m.state_names, res.x[-1].tolist())),
            "last_second": {n: {"mean": float(np.mean(last[n])),
                                "half_peak_to_peak": float(0.5 * np.ptp(last[n]))}
                            for n in names},
            "integrator": {k: res.info[k] for k in ("method", "rtol", "atol", "wall_s", "h",
                                                    "auto") if k in res.info},
            "files": {},
            **validity_record(m.state_names, res.x),
        }
        if out is not None:
            data["files"]["csv"] = str(res.save_csv(Path(out) / "simulation.csv"))
            data["files"]["npz"] = str(res.save_npz(Path(out) / "simulation.npz"))
        if plot is not None:
            from mtbctl.report.timedomain_plots import plot_time_history

            data["files"]["plot"] = str(plot_time_history(res, plot))

        def show(d):
            cols = [Col("signal", "signal", numeric=False), Col("mean", "mean"),
                    Col("half_peak_to_peak", "half p-p"), Col("unit", "unit", numeric=False)]
            rows = [{"signal": n, **v, "unit": m.units.get(n, "")}
                    for n, v in d["last_second"].items()]
            print_table(console, cols, rows, wide=wide,
                        title=f"{d['model']}: last second of {d['t_end_s']:g} s "
                              f"({d['integrator']['method']}, "
                              f"{d['integrator']['wall_s']:.2f} s)")
            for k, f in d["files"].items():
                console.print(f"{k}: {f}")

        emit(data, json_, show)

    @app.command("brake")
    def brake_cmd(
        model: ModelOpt = "single",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        design: DesignOpt = None,
        mu_level: MuLevelOpt = None,
        v0_kmh: Annotated[float, typer.Option("--v0-kmh", help="Initial speed (km/h).",
                                              callback=positive("km/h"))] = 60.0,
        decel: Annotated[float, typer.Option(
            "--decel", help="Constant deceleration (m/s^2).",
            callback=positive("m/s^2"))] = 1.0,
        profile: Annotated[Path | None, typer.Option(
            "--profile", help="CSV speed profile: t (s), v (km/h); replaces v0/decel.",
            callback=input_file)] = None,
        t_on: Annotated[float, typer.Option("--t-on", help="Brake activation (s).",
                                            callback=nonnegative("s"))] = 0.3,
        v_off_kmh: Annotated[float | None, typer.Option(
            "--v-off-kmh", help="Deactivate below this speed (km/h); <= 0: stays on.",
            callback=finite("km/h"))] = 10.0,
        v_eps: Annotated[float, typer.Option(
            "--v-eps", help="Friction regularisation speed near standstill (m/s).",
            callback=positive("m/s"))] = 0.05,
        rtol: RtolOpt = 1e-7,
        method: Annotated[str, typer.Option(
            "--method", help="auto (compiled RK4, h = 0.1 ms, where the model is not "
            "stiff, else CVODES), cvodes, idas, LSODA, BDF, Radau, rk4 or "
            "trapezoidal.")] = "auto",
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        out: OutOpt = None,
        force: ForceOpt = False,
        wide: WideOpt = False,
    ) -> None:
        """Braking manoeuvre to standstill with mu(v) from the fit (2.3)."""
        p = resolve_params(preset, set_, config, model_name=model)
        sc = Scenario(
            v0=kmh_to_ms(v0_kmh), decel=decel,
            profile=_read_profile(profile) if profile else None,
            mu_level=mu_level or "mean", t_on=t_on,
            v_off=kmh_to_ms(v_off_kmh) if v_off_kmh and v_off_kmh > 0 else None,
            v_eps=v_eps, rtol=rtol, integrator=method,
        )
        if profile is None:  # the run's length follows from the ramp; the library checks
            t_run = sc.end_time()  # the exact size, this names the options that set it
            check_memory(f"--v0-kmh {v0_kmh:g} / --decel {decel:g} (a {t_run:.4g} s run)",
                         t_run / sc.dt_out + 1.0, 8.0 * 16, "output samples")
        with about(("--method", method)):
            br = run_braking(model, p, sc, design=design or "original")
        cs = critical_speed(model, p, sc.mu_level, design=design or "original")
        data = br.summary()
        data.update(validity_record(br.sim.state_names, br.sim.x))
        data["critical_speed_kmh"] = cs["critical_kmh"]
        data["integrator"] = {k: br.sim.info[k] for k in ("method", "rtol", "atol", "wall_s",
                                                          "h", "auto") if k in br.sim.info}
        data["hopf_speeds_kmh"] = cs["crossings_kmh"]
        data["files"] = {}
        if out is not None:
            data["files"]["csv"] = str(br.sim.save_csv(Path(out) / "braking.csv"))
            data["files"]["npz"] = str(br.sim.save_npz(Path(out) / "braking.npz"))
            data["files"]["json"] = str(atomic_write_json(Path(out) / "braking.json", data))
        if plot is not None:
            from mtbctl.report.timedomain_plots import plot_braking

            data["files"]["plot"] = str(plot_braking(br, plot))

        def show(d):
            from plant.metrics import METRIC_UNITS

            vc = d["critical_speed_kmh"]
            cols = [Col("metric", "metric", numeric=False), Col("value", "value"),
                    Col("unit", "unit", numeric=False)]
            rows = [{"metric": k, "value": v, "unit": METRIC_UNITS.get(k, "")}
                    for k, v in d["metrics"].items()]
            print_table(console, cols, rows, wide=wide,
                        title=f"{d['model']}: braking (mu {sc.mu_level}), critical speed "
                              f"{'none' if vc is None else f'{vc:.1f} km/h'}")
            w = d["windows"]
            if w["v_kmh"]:
                wcols = [Col("v_kmh", "v", "km/h"), Col("rms_N", "RMS", "N"),
                         Col("mean_N", "mean", "N"), Col("peak_frequency_hz", "peak f", "Hz")]
                wrows = [{c.key: w[c.key][k] for c in wcols}
                         for k in range(0, len(w["v_kmh"]), 5)]
                print_table(console, wcols, wrows, wide=wide,
                            title="F_B vibration over 1 km/h windows (every 5th)")

        emit(data, json_, show)

    @app.command("limitcycle")
    def limitcycle_cmd(
        model: ModelOpt = "single",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        design: DesignOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        t_end: TEndOpt = 10.0,
        rtol: RtolOpt = 1e-10,
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        out: OutOpt = None,
        force: ForceOpt = False,
        wide: WideOpt = False,
    ) -> None:
        """Converge the limit cycle (shooting), its amplitudes, phases, Floquet multipliers."""
        m, p = resolve_plant(model, preset, set_, config, design, speed_kmh, mu_level)
        lc, res = _limit_cycle(m, p, t_end, rtol)
        data = lc.summary()
        data.update(validity_record(lc.state_names, lc.x))
        if out is not None:
            atomic_write_json(Path(out) / "limitcycle.json", data)
        if plot is not None:
            from mtbctl.report.timedomain_plots import plot_phase_portrait

            plot_phase_portrait(lc, plot, res)

        def show(d):
            cols = [Col("name", "signal", numeric=False), Col("amplitude", "half p-p"),
                    Col("mean", "mean"), Col("phase", "phase vs alpha", "deg"),
                    Col("unit", "unit", numeric=False)]
            rows = [{"name": n, "amplitude": a, "mean": d["mean"][n],
                     "phase": d["phase_deg"].get(n), "unit": m.units.get(n, "")}
                    for n, a in d["amplitude"].items()]
            print_table(console, cols, rows, wide=wide,
                        title=f"{d['model']}: limit cycle {d['frequency_hz']:.4g} Hz, "
                              f"T = {d['period_s'] * 1e3:.4g} ms, "
                              f"{'stable' if d['stable'] else 'unstable'}")
            console.print("Floquet multipliers |mu|: " + ", ".join(
                f"{f['abs']:.6f}" for f in d["floquet_multipliers"]))

        emit(data, json_, show)

    @app.command("energy")
    def energy_cmd(
        model: ModelOpt = "single",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        design: DesignOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        t_end: TEndOpt = 10.0,
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        out: OutOpt = None,
        force: ForceOpt = False,
        wide: WideOpt = False,
    ) -> None:
        """Energy balance (4.21)-(4.34) over one period of the limit cycle."""
        m, p = resolve_plant(model, preset, set_, config, design, speed_kmh, mu_level)
        lc, _ = _limit_cycle(m, p, t_end, 1e-10)
        eb = energy_balance(m, p, lc)
        data = eb.summary()
        data.update(validity_record(lc.state_names, lc.x))
        if out is not None:
            atomic_write_json(Path(out) / "energy.json", data)
        if plot is not None:
            from mtbctl.report.timedomain_plots import plot_energy_bars

            plot_energy_bars(eb, plot)

        def show(d):
            print_table(console, [Col("term", "term", numeric=False), Col("J", "energy", "J")],
                        [{"term": n, "J": v} for n, v in d["terms"].items()], wide=wide,
                        title=f"{d['model']}: energy per period "
                              f"({d['period_s'] * 1e3:.4g} ms), positive into the "
                              "subsystem named")
            cols = [Col("balance", "balance", numeric=False),
                    Col("terms", "terms", numeric=False), Col("residual", "residual", "J"),
                    Col("relative", "relative")]
            rows = [{"balance": b, "residual": r, "relative": d["relative_residuals"][b],
                     "terms": " ".join(f"{'+' if s > 0 else '-'}{n}"
                                       for n, s in BALANCES[b].items())}
                    for b, r in d["balances"].items()]
            print_table(console, cols, rows, wide=wide,
                        title="balances (residual without storage terms)")

        emit(data, json_, show)

    @app.command("hopf")
    def hopf_cmd(
        param: Annotated[str, typer.Option("--param", help="Parameter to vary (SI units).")
                         ] = "C_rot",
        range_: Annotated[tuple[float, float], typer.Option(
            "--range", help="LO HI of the parameter (SI units).",
            callback=interval())] = (0.9, 2.0),
        model: ModelOpt = "single",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        design: DesignOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        n_scan: Annotated[int, typer.Option("--n-scan", help="Scan points.",
                                            callback=count(3))] = 41,
        n_branch: Annotated[int, typer.Option(
            "--n-branch", help="Orbits on the periodic branch (0: none).",
            callback=count(0))] = 12,
        amplitude_of: Annotated[str | None, typer.Option(
            "--amplitude-of", help="State/output whose half p-p is the amplitude.")] = None,
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        out: OutOpt = None,
        force: ForceOpt = False,
        wide: WideOpt = False,
    ) -> None:
        """Hopf points along a parameter, Lyapunov coefficient, periodic branch."""
        m, p = resolve_plant(model, preset, set_, config, design, speed_kmh, mu_level)
        lo, hi = range_
        with about(("--param", param)):
            with_param(p, param, lo)
        names = (*m.state_names, *m.output_names)
        if amplitude_of is not None and amplitude_of not in names:
            raise ParameterError(f"--amplitude-of {amplitude_of!r} is not a state or output "
                                 f"of model {m.name!r}; expected one of {', '.join(names)}")
        with Progress(console=console, transient=True, disable=json_) as prog:
            task = prog.add_task("continuing the periodic branch", total=n_branch)
            hr = hopf_analysis(m, p, param, lo, hi, n_scan=n_scan, n_branch=n_branch,
                               amplitude_of=amplitude_of,
                               progress=lambda done, total, label="": prog.update(
                                   task, completed=done, total=total))
        data = hr.summary()
        if data["note"]:
            err_console.print(f"[bold yellow]warning:[/] {data['note']}", highlight=False,
                              soft_wrap=True)
        if out is not None:
            atomic_write_json(Path(out) / "hopf.json", data)
        if plot is not None:
            from mtbctl.report.timedomain_plots import plot_bifurcation

            plot_bifurcation(hr, plot)

        def show(d):
            cols = [Col("value", d["param"], fmt=lambda z: f"{z:.8g}"),
                    Col("frequency_hz", "f", "Hz"), Col("lyapunov_coefficient", "l1"),
                    Col("type", "type", numeric=False),
                    Col("crossing_speed", "dRe/dparam")]
            print_table(console, cols, d["points"], wide=wide,
                        title=f"{d['model']}: Hopf points along {d['param']}")
            if d["branch"]:
                bcols = [Col("parameter", d["param"]), Col("amplitude", "amplitude"),
                         Col("period_ms", "period", "ms"), Col("stable", "stable")]
                brows = [{**b, "period_ms": b["period"] * 1e3} for b in d["branch"]]
                print_table(console, bcols, brows, wide=wide,
                            title=f"periodic branch (amplitude of {d['amplitude_of']})")

        emit(data, json_, show)
