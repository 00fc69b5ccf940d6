"""``mtbctl modes``, ``mtbctl contacts``, ``mtbctl designs``: the four-magnet frame model.

All three build the ``four-magnet`` model (:mod:`plant.frame.model`) for a design and the
preset ``thesis-ch5-frame`` (Tables 5.1/5.3, calibrated lateral-friction share ``kappa``)
unless told otherwise, find the braking-state steady state and report:

- ``modes``: labelled eigenvalues (``label`` ∈ lateral, asym1, sym1, asym2, …, real,
  other; ``freq_hz``, ``re``, ``im``); ``--sweep`` repeats it along the speed (Fig. 5.3);
- ``contacts``: per contact point A1, A2, AZG, … ``closed`` and ``F_N``; ``--sweep`` gives
  the number of closed contacts over μ̃_G and e_z (Fig. 5.1 / Table 5.2);
- ``designs``: compares variants (brake force, normal force, real parts of asym2 and sym1
  along the speed; Figs. 6.3/6.4/6.5 in one table), ``--design-file`` adds user variants;
  ``--braking`` adds a braking manoeuvre from 43.2 km/h per design (Figs. 5.5/6.10,
  :func:`plant.frame.manoeuvre.braking_manoeuvre`; ``--start activation`` is the thesis'
  protocol: brake off at t = 0, on at 0.5 s, off at 7 s; ``--start steady`` starts in the
  braking steady state nudged along asym2).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer

from mtbctl.common import (
    ConfigOpt,
    DesignOpt,
    JsonOpt,
    MuLevelOpt,
    PlotOpt,
    SetOpt,
    SpeedOpt,
    WideOpt,
    console,
    emit,
    err_console,
    resolve_params,
    warn_unused_overrides,
)
from mtbctl.validate import ForceOpt, about, count, finite, input_file, nonnegative, positive
from plant.atomic_io import atomic_savefig
from plant.designs import design_by_name, load_designs
from plant.errors import ParameterError, unknown_choice
from plant.presets import preset as get_preset
from plant.units import kmh_to_ms, ms_to_kmh
from plant.validation import check_finite, check_nonempty

FramePresetOpt = Annotated[
    str, typer.Option("--preset", help="Parameter preset (default thesis-ch5-frame).")
]
SweepOpt = Annotated[bool, typer.Option("--sweep", help="Sweep (speed / mu and e_z).")]
DesignFileOpt = Annotated[
    Path | None, typer.Option("--design-file", help="TOML file with user design variants.",
                              callback=input_file)
]
KappaOpt = Annotated[
    float | None,
    typer.Option("--kappa", help="Lateral-friction share (default: calibrated preset value; "
                 "1 = full Coulomb friction along the sliding velocity).",
                 callback=finite("", 0.0, 1.0)),
]
NModesOpt = Annotated[int, typer.Option("--n-modes", help="Craig–Bampton fixed-interface modes.",
                                        callback=count(1, 200))]

_SWEEP_KMH = (100, 80, 70, 60, 50, 40, 35, 30, 25, 20, 15, 12, 10, 8, 6, 4, 2)


def _setup(preset, sets, config, speed_kmh, mu_level, kappa, design, design_file, n_modes=12):
    from plant.frame.model import frame_model

    if design_file is not None:
        with about(("--design-file", str(design_file))):
            load_designs(design_file)
    params = resolve_params(preset, sets, config, speed_kmh, mu_level)
    if kappa is not None:
        params = params.replace(kappa=kappa)
    with about(("--design", design)):
        model = frame_model(design or "original", params, n_modes=n_modes)
    warn_unused_overrides(model, params, get_preset(preset))
    return model, params


def _save_plot(fig, path: Path) -> None:
    atomic_savefig(fig, path, dpi=120)


def register(app: typer.Typer) -> None:
    """Add ``modes``, ``contacts`` and ``designs`` to ``app``."""

    @app.command("modes")
    def modes_cmd(
        design: DesignOpt = None,
        preset: FramePresetOpt = "thesis-ch5-frame",
        set_: SetOpt = None,
        config: ConfigOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        kappa: KappaOpt = None,
        design_file: DesignFileOpt = None,
        n_modes: NModesOpt = 12,
        sweep: SweepOpt = False,
        as_json: JsonOpt = False,
        plot: PlotOpt = None,
        force: ForceOpt = False,
        wide: WideOpt = False,
    ) -> None:
        """Labelled eigenvalues of the four-magnet frame model in its braking state."""
        from plant.frame.linear_modes import frame_modes
        from plant.frame.steady import frame_steady_state
        from plant.frame.sweeps import speed_sweep

        model, params = _setup(preset, set_, config, speed_kmh, mu_level, kappa, design,
                               design_file, n_modes)
        if sweep:
            speeds = kmh_to_ms(np.array(_SWEEP_KMH))
            with console.status("speed sweep …"):
                rows = speed_sweep(model, params, speeds)
            data = {"design": design or "original", "kappa": params.kappa, "e_z": params.e_z,
                    "sweep": [{"speed_kmh": ms_to_kmh(r["v"]), "mu": r["mu"],
                               "modes": [m.as_dict() for m in r["modes"]
                                         if m.label not in ("real", "other")]}
                              for r in rows]}
        else:
            op = frame_steady_state(model, params)
            modes = [m for m in frame_modes(model, op) if m.label != "real" or m.re > -50]
            data = {"design": design or "original", "speed_kmh": ms_to_kmh(params.v),
                    "kappa": params.kappa, "e_z": params.e_z,
                    "eigenvalues": [m.as_dict() for m in sorted(modes,
                                                                key=lambda m: m.freq_hz)]}

        def show(d):
            from mtbctl.tables import Col, print_table

            if sweep:
                labs = ("lateral", "asym1", "sym1", "asym2")
                speed = Col("speed_kmh", "v", "km/h", lambda z: f"{z:g}")
                cols = [speed, Col("mu", "mu")]
                for lab in labs:
                    cols += [Col(f"f_{lab}", f"f {lab}", "Hz"),
                             Col(f"re_{lab}", f"Re {lab}", "1/s")]
                rows = []
                for r in d["sweep"]:
                    row = {"speed_kmh": r["speed_kmh"], "mu": r["mu"]}
                    for m in r["modes"]:
                        if m["label"] in labs:
                            row[f"f_{m['label']}"], row[f"re_{m['label']}"] = (m["freq_hz"],
                                                                                m["re"])
                    rows.append(row)
                print_table(console, cols, rows, wide=wide, row_header=speed,
                            title=f"modes vs speed ({d['design']}, kappa={d['kappa']:g})")
            else:
                cols = [Col("label", "mode", numeric=False), Col("freq_hz", "f", "Hz"),
                        Col("re", "Re", "1/s"), Col("im", "Im", "rad/s")]
                rows = [m for m in d["eigenvalues"]
                        if not (m["label"] == "other" and m["freq_hz"] > 60)]
                print_table(console, cols, rows, wide=wide,
                            title=f"eigenvalues ({d['design']}, {d['speed_kmh']:.1f} km/h)")

        emit(data, as_json, show)
        if plot is not None and sweep:
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
            for lab in ("lateral", "asym1", "sym1", "asym2"):
                v = [r["speed_kmh"] for r in data["sweep"]
                     if any(m["label"] == lab for m in r["modes"])]
                f = [m["freq_hz"] for r in data["sweep"] for m in r["modes"] if m["label"] == lab]
                re = [m["re"] for r in data["sweep"] for m in r["modes"] if m["label"] == lab]
                ax[0].plot(v, f, "o-", label=lab)
                ax[1].plot(v, re, "o-", label=lab)
            ax[1].axhline(0, color="k", lw=0.8)
            ax[0].set_ylabel("f (Hz)")
            ax[1].set_ylabel("Re λ (1/s)")
            ax[1].set_xlabel("v (km/h)")
            ax[0].legend()
            _save_plot(fig, plot)
            plt.close(fig)

    @app.command("contacts")
    def contacts_cmd(
        design: DesignOpt = None,
        preset: FramePresetOpt = "thesis-ch5-frame",
        set_: SetOpt = None,
        config: ConfigOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        kappa: KappaOpt = None,
        design_file: DesignFileOpt = None,
        sweep: SweepOpt = False,
        as_json: JsonOpt = False,
        plot: PlotOpt = None,
        force: ForceOpt = False,
        wide: WideOpt = False,
    ) -> None:
        """Contact status and normal forces of the magnet–rail contacts."""
        from plant.frame.steady import contacts, frame_steady_state
        from plant.frame.sweeps import contact_sweep

        if sweep:
            set_ = [*(set_ or []), "friction_law=linear"]
        model, params = _setup(preset, set_, config, speed_kmh, mu_level, kappa, design,
                               design_file)
        if sweep:
            mus = np.round(np.arange(0.08, 0.3201, 0.02), 3)
            ezs = np.round(np.arange(0.0, 1.0001, 0.1), 4) * 1e-3
            with console.status("contact sweep …"):
                rows = contact_sweep(model, params, mus, ezs)
            data: dict[str, Any] = {"design": design or "original", "sweep": [
                {"mu_G": r["mu_G"], "e_z_mm": r["e_z"] * 1e3,
                 "n_closed_left": r["n_closed_left"], "closed": r["closed"],
                 "F_N_L": r["F_N_L"]} for r in rows]}
        else:
            op = frame_steady_state(model, params)
            data = {"design": design or "original", "speed_kmh": ms_to_kmh(params.v),
                    "mu": op.outputs["mu_A1"], "e_z_mm": params.e_z * 1e3,
                    "F_B": op.outputs["F_B"], "F_B_A": op.outputs["F_B_A"],
                    "F_B_C": op.outputs["F_B_C"], "F_N_total": op.outputs["F_N_total"],
                    "contacts": {c: {"closed": d["closed"], "F_N": d["F_N"]}
                                 for c, d in contacts(op).items()}}

        def show(d):
            from mtbctl.tables import Col, print_table

            if sweep:
                ez_col = Col("e_z_mm", "e_z", "mm", lambda z: f"{z:g}")
                cols = [ez_col] + [
                    Col(f"n{k}", f"mu {m:.2f}") for k, m in enumerate(mus)]
                rows = []
                for e in ezs:
                    row = {"e_z_mm": e * 1e3}
                    line = [r for r in d["sweep"] if abs(r["e_z_mm"] - e * 1e3) < 1e-9]
                    for k, r in enumerate(line):
                        row[f"n{k}"] = r["n_closed_left"] if r["n_closed_left"] >= 0 else None
                    rows.append(row)
                print_table(console, cols, rows, wide=wide, row_header=ez_col,
                            title="closed contacts of the left magnets vs mu_G (- : no "
                                  "steady state)")
            else:
                cols = [Col("point", "contact", numeric=False),
                        Col("state", "state", numeric=False), Col("F_N", "F_N", "N")]
                rows = [{"point": c, "state": "closed" if v["closed"] else "open",
                         "F_N": v["F_N"]} for c, v in d["contacts"].items()]
                print_table(console, cols, rows, wide=wide,
                            title=f"contacts ({d['design']}, {d['speed_kmh']:.1f} km/h, "
                                  f"mu={d['mu']:.3f}, e_z={d['e_z_mm']:.2f} mm)")

        emit(data, as_json, show)
        if plot is not None and sweep:
            import matplotlib.pyplot as plt

            grid = np.array([[r["n_closed_left"] if r["n_closed_left"] >= 0 else np.nan
                              for r in data["sweep"]
                              if abs(r["e_z_mm"] - e * 1e3) < 1e-9] for e in ezs])
            fig, ax = plt.subplots(figsize=(6, 4))
            im = ax.pcolormesh(mus, ezs * 1e3, grid, shading="nearest", cmap="viridis")
            fig.colorbar(im, label="closed contacts per side")
            ax.set_xlabel("mu_G")
            ax.set_ylabel("e_z (mm)")
            _save_plot(fig, plot)
            plt.close(fig)

    @app.command("designs")
    def designs_cmd(
        designs: Annotated[
            str, typer.Option("--designs", help="Comma-separated design names.")
        ] = "original,d1,d2,d3",
        preset: FramePresetOpt = "thesis-ch5-frame",
        set_: SetOpt = None,
        config: ConfigOpt = None,
        mu_level: MuLevelOpt = None,
        kappa: KappaOpt = None,
        design_file: DesignFileOpt = None,
        speeds_kmh: Annotated[
            str, typer.Option("--speeds-kmh", help="Comma-separated speeds (km/h).")
        ] = "72,50,35,25,20,15,10,5",
        with_map: Annotated[
            bool, typer.Option("--map", help="Also a speed x e_z map per design (Figs. "
                               "6.3-6.5): max Re, normal force, brake force.")
        ] = False,
        map_size: Annotated[
            str, typer.Option("--map-size", help="Map grid N_SPEEDS x N_EZ (72-2 km/h, "
                              "0-1 mm).")
        ] = "15x11",
        braking: Annotated[
            bool, typer.Option("--braking", help="Also a braking manoeuvre 43.2 km/h -> 0 in "
                               "7.5 s per design (Figs. 5.5/6.10; ~10-40 s each).")
        ] = False,
        start: Annotated[
            str, typer.Option("--start", help="Braking start: 'activation' (brake off, on at "
                              "--t-on, off at --t-off; thesis 5.3) or 'steady' (braking "
                              "steady state nudged along asym2).")
        ] = "activation",
        t_on: Annotated[float, typer.Option("--t-on", help="Activation time (s).",
                                            callback=nonnegative("s"))] = 0.5,
        t_off: Annotated[float, typer.Option("--t-off", help="Deactivation time (s).",
                                             callback=positive("s"))] = 7.0,
        t_end: Annotated[float, typer.Option("--t-end", help="End of the braking run (s).",
                                             callback=positive("s"))] = 8.0,
        y_rest_mm: Annotated[
            float | None, typer.Option("--y-rest-mm", help="Lateral offset of the resting "
                                       "frame (mm; activation start; the asymmetric seed; "
                                       "default 1).", callback=finite("mm"))
        ] = None,
        nudge_mm: Annotated[
            float | None, typer.Option("--nudge-mm", help="Initial amplitude at A1 along the "
                                       "asym2 mode (mm; default 0.1 for steady, 0 for "
                                       "activation).", callback=finite("mm"))
        ] = None,
        integrator: Annotated[
            str, typer.Option("--integrator", help="Braking-run integrator: 'trapezoidal' "
                              "(compiled, h = 0.1 ms, default) or 'cvodes' (adaptive BDF, "
                              "about 10x slower; docs/frame.md 'Speed').")
        ] = "trapezoidal",
        as_json: JsonOpt = False,
        plot: PlotOpt = None,
        force: ForceOpt = False,
        wide: WideOpt = False,
    ) -> None:
        """Compare passive design variants: brake force, normal force, mode real parts."""
        from plant.frame.linear_modes import frame_modes, mode_by_label
        from plant.frame.model import frame_model
        from plant.frame.sweeps import continued_steady_state

        if design_file is not None:
            with about(("--design-file", str(design_file))):
                load_designs(design_file)
        params = resolve_params(preset, set_, config, None, mu_level)
        if kappa is not None:
            params = params.replace(kappa=kappa)
        try:
            speeds = [float(s) for s in speeds_kmh.split(",") if s.strip()]
        except ValueError:
            raise ParameterError(f"--speeds-kmh {speeds_kmh!r}: expected numbers") from None
        check_nonempty("--speeds-kmh", speeds, "speed in km/h")
        for vk in speeds:
            check_finite("--speeds-kmh", vk, "km/h", lo=0.0, lo_open=True)
        names = [d.strip() for d in designs.split(",") if d.strip()]
        check_nonempty("--designs", names, "design name")
        for name in names:
            with about(("--designs", name)):
                design_by_name(name)
        if braking:
            from plant.frame.manoeuvre import STARTS

            if start not in STARTS:
                raise unknown_choice("--start", start, STARTS, error=ParameterError)
            if integrator not in ("trapezoidal", "cvodes"):
                raise ParameterError(f"--integrator {integrator!r}: expected 'trapezoidal' or "
                                     "'cvodes'")
            if start == "activation" and not t_on < t_off:
                raise ParameterError(f"--t-off {t_off:g} s must be after --t-on {t_on:g} s")
            if t_on >= t_end:
                raise ParameterError(f"--t-on {t_on:g} s must be before --t-end {t_end:g} s")
        if with_map:
            try:
                n_v, n_e = (int(s) for s in map_size.lower().split("x"))
            except ValueError:
                raise ParameterError(f"--map-size {map_size!r}: expected e.g. 15x11") from None
            if not (2 <= n_v <= 200 and 2 <= n_e <= 200):
                raise ParameterError(f"--map-size {map_size!r}: each size must be in [2, 200]")
        res: dict[str, list[dict[str, Any]]] = {}
        rows: list[dict[str, Any]]
        with console.status("designs …"):
            for name in names:
                model = frame_model(name, params)
                if name == names[0]:
                    warn_unused_overrides(model, params, get_preset(preset))
                rows, x, prev = [], None, None
                for vk in speeds:
                    op = continued_steady_state(model, params, kmh_to_ms(vk), x, prev)
                    x, prev = op.x, params.replace(v=kmh_to_ms(vk))
                    modes = frame_modes(model, op)
                    a2, s1 = mode_by_label(modes, "asym2"), mode_by_label(modes, "sym1")
                    rows.append({"speed_kmh": vk, "F_B": op.outputs["F_B"],
                                 "F_N_total": op.outputs["F_N_total"],
                                 "re_asym2": a2.re if a2 else None,
                                 "f_asym2": a2.freq_hz if a2 else None,
                                 "re_sym1": s1.re if s1 else None,
                                 "max_re": max(m.re for m in modes if m.freq_hz < 60)})
                res[name] = rows
        base = res[names[0]]
        for rows in res.values():
            for r, r0 in zip(rows, base):
                r["F_B_rel"] = r["F_B"] / r0["F_B"]
        data: dict[str, Any] = {"kappa": params.kappa, "e_z": params.e_z, "designs": res}
        maps: dict[str, dict[str, Any]] = {}
        if with_map:
            from plant.frame.stability_map import stability_map

            sp = np.linspace(72.0, 2.0, n_v)
            ez = np.linspace(0.0, 1.0, n_e)
            with console.status("speed x e_z maps …"):
                for name in names:
                    smap = stability_map(frame_model(name, params), params, kmh_to_ms(sp),
                                         ez * 1e-3, labels=())
                    maps[name] = {"speeds_kmh": sp, "e_z_mm": ez, "max_re": smap["max_re"],
                                  "F_N_total": smap["F_N_total"], "F_B": smap["F_B"],
                                  "unstable_share": float(np.nanmean(smap["max_re"] > 0))}
            data["map"] = maps
        runs: dict[str, tuple[Any, Any]] = {}
        if braking:
            from rich.progress import Progress

            from plant.frame.manoeuvre import braking_manoeuvre
            with Progress(console=err_console, transient=True) as prog:
                task = prog.add_task("braking runs", total=len(names))
                for name in names:
                    run, summ = braking_manoeuvre(
                        frame_model(name, params), params, t_end=t_end, start=start,
                        t_on=t_on, t_off=t_off,
                        y_rest_m=None if y_rest_mm is None else y_rest_mm * 1e-3,
                        nudge_m=None if nudge_mm is None else nudge_mm * 1e-3,
                        method=integrator)
                    runs[name] = (run, summ)
                    prog.advance(task)
            info0 = runs[names[0]][0].info
            data["braking"] = {"start": start, "t_on": t_on if start == "activation" else 0.0,
                               "t_off": t_off if start == "activation" else None,
                               "t_end": t_end, "y_rest_mm": info0["y_rest_m"] * 1e3,
                               "nudge_mm": info0["nudge_m"] * 1e3,
                               "designs": {n: s.as_dict() for n, (_, s) in runs.items()}}

        def show(d):
            from mtbctl.tables import Col, fmt_num, print_table

            def signed(z):
                return "-" if z is None else f"{z:+.3f}"

            def kilo(z):
                return fmt_num(z / 1e3)

            cols = [Col("design", "design", numeric=False),
                    Col("speed_kmh", "v", "km/h", lambda z: f"{z:g}"),
                    Col("F_B", "F_B", "kN", kilo), Col("F_B_rel", "F_B rel"),
                    Col("F_N_total", "F_N", "kN", kilo),
                    Col("re_asym2", "Re asym2", "1/s", signed),
                    Col("re_sym1", "Re sym1", "1/s", signed),
                    Col("max_re", "max Re", "1/s", signed)]
            rows = [{"design": name, **r} for name, rs in d["designs"].items() for r in rs]
            print_table(console, cols, rows, wide=wide,
                        title=f"designs (kappa={d['kappa']:g}, e_z={d['e_z'] * 1e3:.2f} mm)")
            for name, mp in d.get("map", {}).items():
                console.print(f"{name}: unstable share of the speed x e_z map "
                              f"{mp['unstable_share'] * 100:.1f} %, max Re "
                              f"{np.nanmax(mp['max_re']):+.2f} 1/s")
            if "braking" in d:
                b = d["braking"]

                def num(z, fmt):
                    return "-" if z is None or not np.isfinite(z) else format(z, fmt)

                brows = []
                for name, s in b["designs"].items():
                    pp = "/".join(num(s["fb_pp_kN"][k], ".1f") for k in (">30", "15-25", "<10"))
                    lb = s["losses_by_band"]["15-25"]
                    brows.append({
                        "design": name, "onset_t": s["onset_t"], "onset_v": s["onset_kmh"],
                        "env": s["envelope_max_N"] / 1e3, "pp": pp,
                        "loss": f"{s['stop_contact_losses']['A']}/"
                                f"{s['stop_contact_losses']['C']}",
                        "loss_band": f"{lb['A']}/{lb['C']}",
                        "corr": num(s["lr_correlation"], "+.2f")})
                bcols = [Col("design", "design", numeric=False),
                         Col("onset_t", "onset t", "s"), Col("onset_v", "onset v", "km/h"),
                         Col("env", "max env", "kN"),
                         Col("pp", "F_B,A p-p >30/15-25/<10 km/h", "kN", str),
                         Col("loss", "stop losses A/C", fmt=str),
                         Col("loss_band", "losses 15-25 km/h A/C", fmt=str),
                         Col("corr", "L/R corr 15-25 km/h", fmt=str)]
                print_table(console, bcols, brows, wide=wide,
                            title=f"braking 43.2 km/h -> 0 (start={b['start']})")

        emit(data, as_json, show)
        if plot is not None:
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
            for name, rows in res.items():
                v = [r["speed_kmh"] for r in rows]
                ax[0].plot(v, [r["F_B"] / 1e3 for r in rows], "o-", label=name)
                ax[1].plot(v, [np.nan if r["re_asym2"] is None else r["re_asym2"]
                               for r in rows], "o-", label=name)
            ax[1].axhline(0, color="k", lw=0.8)
            ax[0].set_ylabel("F_B (kN)")
            ax[1].set_ylabel("Re λ asym2 (1/s)")
            ax[1].set_xlabel("v (km/h)")
            ax[0].legend()
            _save_plot(fig, plot)
            plt.close(fig)
            if maps:
                fig, ax = plt.subplots(3, len(maps), figsize=(3.2 * len(maps), 8),
                                       squeeze=False, sharex=True, sharey=True)
                for k, (name, mp) in enumerate(maps.items()):
                    ext = (mp["e_z_mm"], mp["speeds_kmh"])
                    v = np.nanmax(np.abs(mp["max_re"]))
                    ax[0, k].pcolormesh(*ext, mp["max_re"], cmap="RdYlGn_r", vmin=-v, vmax=v,
                                        shading="nearest")
                    ax[0, k].contour(*ext, mp["max_re"], levels=[0.0], colors="k")
                    ax[0, k].set_title(f"{name}: max Re λ")
                    ax[1, k].pcolormesh(*ext, mp["F_N_total"] / 1e3, shading="nearest")
                    ax[1, k].set_title("Σ F_N (kN)")
                    ax[2, k].pcolormesh(*ext, mp["F_B"] / maps[names[0]]["F_B"],
                                        shading="nearest", cmap="coolwarm")
                    ax[2, k].set_title(f"F_B / F_B({names[0]})")
                    ax[2, k].set_xlabel("e_z (mm)")
                for row in ax:
                    row[0].set_ylabel("v (km/h)")
                _save_plot(fig, plot.with_name(plot.stem + "_map" + plot.suffix))
                plt.close(fig)
            if runs:
                fig, ax = plt.subplots(len(runs) + 1, 1, figsize=(8, 2.4 * (len(runs) + 1)),
                                       sharex=True, squeeze=False)
                ax = ax[:, 0]
                first = next(iter(runs.values()))[0]
                ax[0].plot(first.t, ms_to_kmh(first["v"]))
                ax[0].set_ylabel("v (km/h)")
                for k, (name, (r, _)) in enumerate(runs.items(), start=1):
                    ax[k].plot(r.t, r["F_B_A"] / 1e3, lw=0.5, label="F_B,A")
                    ax[k].plot(r.t, r["F_B_C"] / 1e3, lw=0.5, label="F_B,C")
                    ax[k].set_ylabel(f"{name}: F_B (kN)")
                    ax[k].legend(loc="upper left")
                ax[-1].set_xlabel("t (s)")
                _save_plot(fig, plot.with_name(plot.stem + "_braking" + plot.suffix))
                plt.close(fig)
