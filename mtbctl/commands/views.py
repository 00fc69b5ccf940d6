"""``mtbctl campbell``, ``mtbctl loop`` and ``mtbctl compare``: engineering views.

- ``campbell``: frequency and damping ratio of every labelled mode against speed, per
  design (mtbctl/views.py).
- ``loop``: Bode, Nyquist and sensitivity of a designed controller's loop.
- ``compare``: a measured braking run (CSV: t, F_B / acc / i, optional v_kmh) against a
  simulation of the same manoeuvre: overlay plot and RMS / PSD peak per speed window
  (mtbctl/measured.py).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from mtbctl.common import (
    ConfigOpt,
    ForceOpt,
    JsonOpt,
    ModelOpt,
    PlotOpt,
    PresetOpt,
    SetOpt,
    WideOpt,
    console,
    emit,
    resolve_params,
)
from mtbctl.validate import input_file, nonnegative, positive

__all__ = ["register"]

SIGNAL_CHOICES = ("F_B", "acc", "i")


def _designs(text: str) -> list[str]:
    from plant.designs import design_by_name
    from plant.errors import ParameterError

    names = [d.strip() for d in text.split(",") if d.strip()]
    if not names:
        raise ParameterError(f"--designs {text!r}: give at least one design name")
    for n in names:
        try:
            design_by_name(n)
        except Exception as exc:  # the registry's own message lists the valid names
            raise ParameterError(f"--designs {n!r}: {exc}") from None
    return names


def _speeds(text: str) -> list[float]:
    from plant.errors import ParameterError

    try:
        if ":" in text:
            lo, hi, n = text.split(":")
            vals = np.linspace(float(lo), float(hi), int(n)).tolist()
        else:
            vals = [float(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ParameterError(f"--speeds-kmh {text!r}: expected LO:HI:N or a comma "
                             "list of speeds in km/h") from None
    if not vals or min(vals) <= 0 or len(vals) > 2000:
        raise ParameterError(f"--speeds-kmh {text!r}: need 1..2000 speeds > 0 km/h")
    return vals


def register(app: typer.Typer) -> None:
    """Add ``campbell``, ``loop`` and ``compare`` to ``app``."""

    @app.command("campbell")
    def campbell_cmd(
        model: ModelOpt = "four-magnet-lever",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        designs: Annotated[str, typer.Option(
            "--designs", help="Comma-separated designs (original, d1, d2, d3, parallel).")
        ] = "original",
        speeds_kmh: Annotated[str, typer.Option(
            "--speeds-kmh", help="LO:HI:N (km/h) or a comma list.")] = "5:80:40",
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        wide: WideOpt = False,
        force: ForceOpt = False,
    ) -> None:
        """Campbell diagram: frequency and damping of every labelled mode against speed.

        Friction follows mu(v) of the model's characteristic at each speed (with the
        linear law: mu and k_mu from the fit (2.3) at the speed). About 0.1 s per speed
        on the lever models, 1-2 s per speed on four-magnet (plus its build).
        """
        from mtbctl.progress import progress_bar
        from mtbctl.validate import about
        from mtbctl.views import campbell_data, plot_campbell
        from plant.models import get_model

        params = resolve_params(preset, set_, config, model_name=model)
        names = _designs(designs)
        speeds = _speeds(speeds_kmh)
        if model != "four-magnet":
            with about(("--model", model)):
                get_model(model, params)  # an unknown model fails before any work
        with progress_bar("campbell", enabled=not json_) as cb, about(("--model", model)):
            data = campbell_data(model, params, speeds, names, progress=cb)
        if plot is not None:
            plot_campbell(data, plot)

        def show(d):
            from mtbctl.tables import Col, print_table

            v = d["speeds_kmh"]
            idx = sorted({0, len(v) // 2, len(v) - 1})
            rows = []
            for design, table in d["designs"].items():
                for lab, q in table.items():
                    row = {"design": design, "mode": lab}
                    for i in idx:
                        row[f"f{i}"] = q["freq_hz"][i]
                        row[f"z{i}"] = 100 * q["damping_ratio"][i]
                    rows.append(row)
            cols = [Col("design", "design", numeric=False), Col("mode", "mode", numeric=False)]
            for i in idx:
                cols += [Col(f"f{i}", f"f @{v[i]:g} km/h", "Hz"),
                         Col(f"z{i}", f"ζ @{v[i]:g} km/h", "%")]
            print_table(console, cols, rows, title=f"Campbell, {d['model']}", wide=wide)
            if plot is None:
                console.print("[dim]--plot FILE.png draws every speed[/]")

        emit(data, json_, show)

    @app.command("loop")
    def loop_cmd(
        kind: Annotated[str, typer.Argument(help="lqr or lqg.")] = "lqr",
        model: ModelOpt = "single",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        inputs: Annotated[str, typer.Option(
            "--inputs", help="voltage, pressure or both.")] = "voltage",
        sample_time: Annotated[float, typer.Option(
            "--sample-time", help="Controller sample time (s).",
            callback=positive("s"))] = 1e-3,
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        force: ForceOpt = False,
    ) -> None:
        """Bode, Nyquist and sensitivity of a designed controller's loop (python-control).

        The loop is broken at each controlled plant input with the others closed (for
        LQG the Kalman predictor is part of the loop). Ms = max |S| is the peak
        sensitivity; 1/Ms the smallest distance of the Nyquist curve to -1.
        """
        from controllers.linear_plant import linear_plant
        from controllers.lqr import StateFeedback, design_lqr
        from controllers.observer import LQGController, design_lqg
        from mtbctl.validate import about
        from mtbctl.views import loop_frequency_data, plot_loop
        from plant.errors import ParameterError

        if kind not in ("lqr", "lqg"):
            raise ParameterError(f"loop kind {kind!r}: expected lqr or lqg")
        if inputs not in ("voltage", "pressure", "both"):
            raise ParameterError(f"--inputs {inputs!r}: expected voltage, pressure or both")
        params = resolve_params(preset, set_, config, model_name=model)
        with about(("--model", model)):
            lp = linear_plant(model, params, actuation="both")
        ctrl: StateFeedback | LQGController
        if kind == "lqr":
            ctrl = design_lqr(lp, inputs, sample_time=sample_time)
        elif kind == "lqg":
            ctrl = design_lqg(lp, inputs, sample_time=sample_time)
        else:
            raise ParameterError(f"loop kind {kind!r}: expected lqr or lqg")
        fr = loop_frequency_data(ctrl, lp)
        if plot is not None:
            plot_loop(fr, plot, f"{ctrl.name} on {model}")
        margins = ctrl.design_info.get("margins", {})
        data = {"controller": ctrl.name, "model": model,
                "inputs": {n: {"Ms": d["Ms"], **margins.get(n, {})} for n, d in fr.items()},
                "frequency_response": fr}

        def show(d):
            for n, m in d["inputs"].items():
                console.print(f"{d['controller']} at {n}: Ms = {m['Ms']:.3g} "
                              f"({20 * np.log10(m['Ms']):.2f} dB), gain margin "
                              f"{m.get('gm_db', float('nan')):.3g} dB, phase margin "
                              f"{m.get('pm_deg', float('nan')):.3g} deg")

        emit(data, json_, show)

    @app.command("compare")
    def compare_cmd(
        measured: Annotated[Path, typer.Argument(
            help="CSV with t (s) and F_B (N), acc (m/s^2) or i (A); optional v_kmh.",
            callback=input_file)],
        signal: Annotated[str, typer.Option("--signal", help="F_B, acc or i.")] = "F_B",
        model: ModelOpt = "single",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        v0_kmh: Annotated[float | None, typer.Option(
            "--v0-kmh", help="Initial speed of the simulation (km/h) when the file has no "
            "speed column (default 40).", callback=positive("km/h"))] = None,
        decel: Annotated[float, typer.Option(
            "--decel", help="Deceleration (m/s^2) when the file has no speed.",
            callback=positive("m/s^2"))] = 1.0,
        t_on: Annotated[float, typer.Option("--t-on", help="Brake activation (s).",
                                            callback=nonnegative("s"))] = 0.3,
        window_kmh: Annotated[float, typer.Option(
            "--window-kmh", help="Speed window width (km/h).",
            callback=positive("km/h"))] = 5.0,
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        wide: WideOpt = False,
        force: ForceOpt = False,
    ) -> None:
        """Compare a measured braking run with a simulation: RMS and PSD peak per window.

        The simulation follows the measured speed (column v_kmh) when the file has one,
        else --v0-kmh and --decel; the brake is switched on at --t-on.
        """
        from mtbctl.measured import compare_windows, load_measured, plot_comparison
        from plant.errors import ParameterError, unknown_choice
        from plant.scenarios import Scenario, run_braking
        from plant.schedules import Schedule
        from plant.units import kmh_to_ms

        if signal not in SIGNAL_CHOICES:
            raise unknown_choice("--signal", signal, SIGNAL_CHOICES, error=ParameterError)
        meas = load_measured(measured)
        params = resolve_params(preset, set_, config, model_name=model)
        if meas.v_kmh is not None:
            if np.any(meas.v_kmh < 0):
                raise ParameterError("measured v_kmh has negative speeds")
            # a few hundred breakpoints are plenty for a speed profile
            k = np.unique(np.linspace(0, meas.t.size - 1, 400).astype(int))
            prof = Schedule(tuple(meas.t[k] - meas.t[0]), tuple(kmh_to_ms(meas.v_kmh[k])),
                            kind="linear")
            sc = Scenario(profile=prof, t_on=t_on, v_off=None,
                          t_end=float(meas.t[-1] - meas.t[0]))
        else:
            sc = Scenario(v0=kmh_to_ms(v0_kmh if v0_kmh is not None else 40.0),
                          decel=decel, t_on=t_on, v_off=None)
        br = run_braking(model, params, sc)
        sim = br.sim
        cmp = compare_windows(meas, sim, signal, width_kmh=window_kmh, t_start=t_on)
        if plot is not None:
            plot_comparison(meas, sim, cmp, plot)
        data = {k: v for k, v in cmp.items() if k not in ("measured", "simulated",
                                                          "v_meas_kmh")}
        data["model"] = model
        data["measured_file"] = meas.source

        def show(d):
            from mtbctl.tables import Col, print_table

            u = d["unit"]
            print_table(console, [Col("v_kmh", "v", "km/h"),
                                  Col("rms_meas", "RMS meas", u), Col("rms_sim", "RMS sim", u),
                                  Col("peak_hz_meas", "peak meas", "Hz"),
                                  Col("peak_hz_sim", "peak sim", "Hz")], d["rows"],
                        title=f"{d['signal']}: {d['measured_file']} vs {d['model']} "
                              f"({d['width_kmh']:g} km/h windows)", wide=wide)

        emit(data, json_, show)
