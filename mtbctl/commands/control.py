"""``mtbctl design``, ``mtbctl evaluate`` and ``mtbctl export``: active damping.

- ``design {lqr,lqg,scheduled}``: design on the linearised actuated plant (voltage
  supply + pneumatic cylinder, plant/actuators.py); prints gains, closed-loop poles and
  loop margins. JSON keys: ``K`` (and ``L``, ``M`` for lqg), ``closed_loop_eigenvalues``
  (list of ``{re, im}``), ``open_loop_eigenvalues``, ``input_names``, ``state_names``,
  ``measurements``, ``controlled_inputs``, ``sample_time``, ``margins``,
  ``riccati_residual`` (+ ``robustness`` {level: {v_kmh, max_re, open_loop_max_re,
  max_re_overall, unstable_v_kmh}} with ``--robustness``); ``--out FILE.json`` also
  writes the full export.
- ``evaluate --controller NAME --scenario NAME`` (both repeatable): nonlinear runs of
  controllers.evaluation; ``--policy [NAME=]PATH`` (repeatable) adds an exported RL
  policy (``policy.json``/``policy.npz`` of controllers/rl/export.py) as controller
  ``rl-NAME`` (NAME default: the file's stem, or its folder for ``policy``/
  ``best_policy`` files, e.g. ``rl-ppo-single-voltage-stack4``); JSON
  ``{"runs": [{controller, scenario, model, metrics, baseline, info}]}`` with the
  metric keys of plant/metrics.py.
- ``export --controller NAME --format json|mat|c --out FILE [--force]``: design and
  write, or ``--from FILE.json`` to convert an existing export.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.table import Table

from mtbctl.common import (
    ConfigOpt,
    JsonOpt,
    ModelOpt,
    MuLevelOpt,
    PlotOpt,
    SetOpt,
    SpeedOpt,
    WideOpt,
    console,
    emit,
    resolve_params,
    warn_unused_overrides,
)
from mtbctl.validate import (
    ForceOpt,
    about,
    count,
    input_file,
    nonnegative,
    output_file,
    positive,
)
from plant.atomic_io import atomic_savefig
from plant.errors import ModelError, ParameterError, unknown_choice

InputsOpt = Annotated[
    str, typer.Option("--inputs", help="Controlled inputs: voltage, pressure or both.")
]
TsOpt = Annotated[
    float, typer.Option("--sample-time", help="Sample time in s (0: continuous design).",
                        callback=nonnegative("s"))
]
RelOpt = Annotated[float, typer.Option("--rel", help="Bryson factor on the state scales.",
                                       callback=positive())]
MeasureOpt = Annotated[
    list[str] | None,
    typer.Option("--measure", help="LQG measurement (repeatable); default currents + stop forces."),
]
ActuationOpt = Annotated[
    str, typer.Option("--actuation", help="Actuators on the plant: voltage, pressure, both, "
                      "pressure-individual, both-individual (one cylinder per magnet); "
                      "four-magnet also voltage-per-loop, both-individual-per-loop (one "
                      "converter per electrical loop).")
]


def _policy_name(spec: str) -> tuple[str, Path]:
    """``NAME=PATH`` or ``PATH`` of ``--policy`` -> (name, path); checks the files exist."""
    name, sep, path_s = spec.partition("=")
    if not sep:
        name, path_s = "", spec
    path = Path(path_s)
    stem = path.with_suffix("") if path.suffix in (".json", ".npz") else path
    missing = [str(stem.with_suffix(s)) for s in (".json", ".npz")
               if not stem.with_suffix(s).is_file()]
    if missing:
        raise ModelError(f"--policy {spec!r}: no policy export at {', '.join(missing)} "
                         "(expected policy.json + policy.npz of mtbctl rl train)")
    if not name:
        name = stem.parent.name if stem.name in ("policy", "best_policy") else stem.name
        if stem.name == "best_policy":
            name += "-best"
    if not name or any(c.isspace() for c in name):
        raise ModelError(f"--policy {spec!r}: policy name {name!r} is empty or has spaces; "
                         "pass NAME=PATH")
    return name, path


def _check_scenario_e_z(params, preset_params, scenarios: list[str]) -> None:
    """Refuse an e_z override (``--set``/``--config``) that a frame scenario would replace
    by its own e_z, and say how to change the scenario's instead."""
    from controllers.scenarios import scenario_by_name

    if params.e_z == preset_params.e_z:
        return
    for name in scenarios:
        sc = scenario_by_name(name)
        if sc.e_z is not None and sc.e_z != params.e_z:
            raise ParameterError(
                f"e_z = {params.e_z!r} m (--set/--config) would be replaced by scenario "
                f"{name!r}'s own e_z = {sc.e_z * 1e3:g} mm; change the scenario's instead: "
                f"--scenario '{name.partition(':')[0]}:e_z_mm={params.e_z * 1e3:g}'")


def _register_policies(specs: list[str] | None) -> list[str]:
    """Register every ``--policy`` as a harness controller; returns the names."""
    if not specs:
        return []
    from controllers.rl.policy import register_policy

    out = []
    for spec in specs:
        name, path = _policy_name(spec)
        try:
            out.append(register_policy(name, path))
        except (ValueError, KeyError) as exc:
            raise ModelError(f"--policy {spec!r}: {exc}") from exc
    return out


def _eig_list(E) -> list[dict[str, float]]:
    return [{"re": float(np.real(e)), "im": float(np.imag(e))} for e in np.asarray(E)]


DESIGN_KINDS = ("lqr", "lqg", "scheduled")


def _design(kind: str, model: str, params, preset: str, inputs: str, ts: float | None,
            rel: float, measure, actuation: str):
    from controllers.linear_plant import linear_plant

    if kind not in DESIGN_KINDS:
        raise unknown_choice("design kind", kind, DESIGN_KINDS, error=ParameterError)
    from plant.presets import default_preset_name
    from plant.presets import preset as get_preset

    with about(("--model", model), ("--actuation", actuation)):
        lp = linear_plant(model, params, actuation=actuation, preset_name=preset)
    warn_unused_overrides(lp.model, params, get_preset(preset or default_preset_name(model)))
    with about(("--inputs", inputs), ("--measure", measure)):
        return _design_on(kind, lp, params, inputs, ts, rel, measure)


def _design_on(kind, lp, params, inputs, ts, rel, measure):
    from controllers.lqr import design_lqr
    from controllers.observer import design_lqg
    from controllers.scheduling import design_scheduled

    if kind == "lqr":
        ctrl = design_lqr(lp, inputs, sample_time=ts, rel=rel)
    elif kind == "lqg":
        meas = tuple(measure) if measure else None
        ctrl = design_lqg(lp, inputs, meas, sample_time=ts or 1e-3, rel=rel)
    elif kind == "scheduled":
        from mtbctl.progress import progress_bar

        with progress_bar("scheduled designs") as cb:
            ctrl = design_scheduled(lp.model, params, inputs=inputs, sample_time=ts, rel=rel,
                                    meta=lp.meta, progress=cb)
    else:
        raise typer.BadParameter(f"design kind {kind!r}; expected lqr, lqg or scheduled")
    return ctrl, lp


def _design_summary(ctrl, lp) -> dict:
    d = ctrl.design_info
    out = {
        "name": ctrl.name,
        "type": d["type"],
        "model": lp.model.name,
        "K": np.asarray(ctrl.K),
        "closed_loop_eigenvalues": _eig_list(d["closed_loop_eigenvalues"]),
        "input_names": list(lp.input_names),
        "controlled_inputs": d["controlled_inputs"],
        "state_names": list(lp.state_names),
        "measurements": list(ctrl.measurements),
        "sample_time": ctrl.sample_time,
        "discrete": d.get("discrete", True),
        "operating_point": lp.operating_point_dict(),
    }
    if "open_loop_eigenvalues" in d:
        out["open_loop_eigenvalues"] = _eig_list(d["open_loop_eigenvalues"])
    for key in ("margins", "riccati_residual", "state_scale", "input_scale",
                "estimator_riccati_residual", "closed_loop_max_re_per_speed",
                "open_loop_max_re_per_speed", "v_grid_kmh"):
        if key in d:
            out[key] = d[key]
    if d["type"] == "lqg":
        out["L"] = np.asarray(d["L"])
        out["M"] = np.asarray(d["M"])
        out["estimator_eigenvalues"] = _eig_list(d["estimator_eigenvalues"])
    return out


def _pole_plot(summary: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for key, mk, lab in (("open_loop_eigenvalues", "x", "open loop"),
                         ("closed_loop_eigenvalues", "o", "closed loop")):
        if key in summary:
            E = summary[key]
            ax.plot([e["re"] for e in E], [e["im"] / (2 * np.pi) for e in E], mk, label=lab,
                    mfc="none")
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlim(-120, 20)
    ax.set_xlabel("Re λ (1/s)")
    ax.set_ylabel("Im λ / 2π (Hz)")
    ax.set_title(f"{summary['name']} on {summary['model']}")
    ax.legend()
    ax.grid(alpha=0.3)
    atomic_savefig(fig, path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def _runs_plot(runs, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    shown_base = set()
    for r in runs:
        for res, lab, style in ((r.sim, f"{r.controller} / {r.scenario}", "-"),
                                (r.sim_baseline, f"none / {r.scenario}", ":")):
            if style == ":" and r.scenario in shown_base:
                continue
            axes[0].plot(res.t, res["F_B"] / 1e3, style, lw=0.8, label=lab)
            axes[1].plot(res.t, res.x[:, 0], style, lw=0.8)
            volt = [i for i, n in enumerate(res.input_names)
                    if n in ("u_cmd", "u_src") or n.startswith("u_cmd_")]
            for i in volt:  # one line per converter (per loop with --loop-sources)
                axes[2].plot(res.t, res.u[:, i], style, lw=0.8)
        shown_base.add(r.scenario)
    axes[0].set_ylabel("F_B (kN)")
    axes[1].set_ylabel(f"{runs[0].sim.state_names[0]} (rad)")
    axes[2].set_ylabel("voltage command (V)")
    axes[2].set_xlabel("t (s)")
    axes[0].legend(fontsize=7, ncol=2)
    for ax in axes:
        ax.grid(alpha=0.3)
    atomic_savefig(fig, path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def register(app: typer.Typer) -> None:
    """Add ``design``, ``evaluate`` and ``export`` to ``app``."""

    @app.command("design")
    def design_cmd(
        kind: Annotated[str, typer.Argument(help="lqr, lqg or scheduled")],
        model: ModelOpt = "single",
        preset: Annotated[str | None, typer.Option(
            "--preset", help="Parameter preset; default thesis-ch4 (thesis-ch5-lever4 on "
            "four-magnet-lever*, thesis-ch5-frame on four-magnet).")] = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        inputs: InputsOpt = "voltage",
        sample_time: TsOpt = 1e-3,
        rel: RelOpt = 10.0,
        measure: MeasureOpt = None,
        actuation: ActuationOpt = "both",
        out: Annotated[Path | None, typer.Option("--out", help="Also export JSON here.",
                                                 callback=output_file((".json",)))] = None,
        force: ForceOpt = False,
        robust: Annotated[bool, typer.Option(
            "--robustness", help="Closed-loop max Re over 5-70 km/h for high/mean/low mu.")]
        = False,
        json_: JsonOpt = False,
        plot: PlotOpt = None,
    ) -> None:
        """Design an LQR, LQG or gain-scheduled controller; print gains, poles, margins."""
        from controllers.catalogue import default_preset_name
        from controllers.export import export_json

        preset = preset or default_preset_name(model)
        params = resolve_params(preset, set_, config, speed_kmh, mu_level)
        ctrl, lp = _design(kind, model, params, preset, inputs, sample_time or None, rel,
                           measure, actuation)
        summary = _design_summary(ctrl, lp)
        if robust:
            from controllers.robustness import robustness

            summary["robustness"] = robustness(ctrl, lp.model, params,
                                               sample_time=ctrl.sample_time or 1e-3)
        if out is not None:
            export_json(ctrl, out, force=force, units=lp.model.units)
            summary["export"] = str(out)
        if plot is not None:
            _pole_plot(summary, plot)

        def show(s):
            t = Table(title=f"{s['name']} on {s['model']} (sample time {s['sample_time']} s)")
            t.add_column("input")
            K = np.asarray(s["K"])
            if K.ndim == 3:  # scheduled: show the gains at the middle grid speed
                K = K[K.shape[0] // 2]
            names = s["state_names"]
            for n in names[: K.shape[1]]:
                t.add_column(n, justify="right")
            for i, n in enumerate(s["controlled_inputs"]):
                t.add_row(n, *[f"{v:.4g}" for v in K[i]])
            console.print(t)
            e = Table(title="closed-loop eigenvalues (s-plane)")
            e.add_column("Re (1/s)", justify="right")
            e.add_column("Im/2π (Hz)", justify="right")
            for ev in s["closed_loop_eigenvalues"][:8]:
                e.add_row(f"{ev['re']:.4g}", f"{ev['im'] / (2 * np.pi):.4g}")
            console.print(e)
            loop = "LQG loop (plant + Kalman predictor + gain)" if s["type"] == "lqg" \
                else "state-feedback loop"
            for n, mg in (s.get("margins") or {}).items():
                sm = f", stability margin min|1+L| {mg['sm']:.3g}" if "sm" in mg else ""
                console.print(f"margins of the {loop} at {n}: gain {mg['gm_db']:.3g} dB, "
                              f"phase {mg['pm_deg']:.3g} deg{sm}")
            if s["type"] == "lqg":
                from mtbctl.tables import Col, print_table

                L = np.asarray(s["L"])
                meas = s["measurements"]
                rows = [{"state": n, **{m: L[i, j] for j, m in enumerate(meas)}}
                        for i, n in enumerate(s["state_names"][: L.shape[0]])]
                print_table(console, [Col("state", "state", numeric=False),
                                      *[Col(m, m) for m in meas]], rows,
                            title="Kalman predictor gain L (x^+ = F x^ + B u + L (y - H x^))")
            if "riccati_residual" in s:
                console.print(f"Riccati residual {s['riccati_residual']:.2e}")
            for lvl, r in (s.get("robustness") or {}).items():
                console.print(f"mu {lvl}: closed-loop max Re {r['max_re_overall']:.3g} 1/s; "
                              f"unstable at {r['unstable_v_kmh'] or 'no'} km/h")

        emit(summary, json_, show)

    @app.command("evaluate")
    def evaluate_cmd(
        controller: Annotated[list[str] | None, typer.Option(
            "--controller", "-c", help="Controller or passive design (repeatable).")] = None,
        policy: Annotated[list[str] | None, typer.Option(
            "--policy", help="Exported RL policy [NAME=]PATH (policy.json/.npz), run as "
            "controller rl-NAME (repeatable).")] = None,
        scenario: Annotated[list[str] | None, typer.Option(
            "--scenario", help="Scenario (repeatable); default nominal (frame-const20-ez047 "
            "on four-magnet). NAME:key=value,... modifies one: e_z_mm, mu, v0_kmh, decel, "
            "v_end_kmh, kick, t_end_s (e.g. frame-brake-ez045:e_z_mm=0.3,mu=high).")] = None,
        model: ModelOpt = "single",
        preset: Annotated[str | None, typer.Option(
            "--preset", help="Parameter preset; default thesis-ch4 (thesis-ch5-lever4 on "
            "four-magnet-lever*, thesis-ch5-frame on four-magnet).")] = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        sample_time: TsOpt = 1e-3,
        noise: Annotated[bool, typer.Option("--noise/--no-noise",
                                            help="Seeded sensor noise.")] = True,
        seed: Annotated[int, typer.Option("--seed", help="Noise seed.",
                                              callback=count(0))] = 0,
        loop_sources: Annotated[bool, typer.Option(
            "--loop-sources", help="four-magnet: one DC converter per electrical loop "
            "(inputs u_cmd_<loop>, e.g. with design-d3+lqr-voltage-hp).")] = False,
        integrator: Annotated[str, typer.Option(
            "--integrator", help="auto (trapezoidal h = 0.1 ms on four-magnet, the frame "
            "table's, else CVODES), cvodes or trapezoidal.")] = "auto",
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        force: ForceOpt = False,
        wide: WideOpt = False,
    ) -> None:
        """Run controllers on scenarios (nonlinear) against the uncontrolled baseline."""
        from controllers.evaluation import INTEGRATORS

        if integrator not in INTEGRATORS:
            raise unknown_choice("--integrator", integrator, INTEGRATORS,
                                 error=ParameterError)
        from controllers.catalogue import split_combination
        from controllers.evaluation import evaluate_many, metrics_table
        from controllers.scenarios import scenario_by_name

        for c in controller or []:
            with about(("--controller", c)):
                split_combination(c)
        names = [*(controller or []), *_register_policies(policy)]
        for sc in scenario or []:
            with about(("--scenario", sc)):
                scenario_by_name(sc)
        if not names:
            raise ParameterError("pass at least one --controller or --policy")
        from controllers.catalogue import default_preset_name
        from controllers.scenarios import FRAME_MODELS

        params = resolve_params(preset or default_preset_name(model), set_, config)
        default_sc = "frame-const20-ez047" if model in FRAME_MODELS else "nominal"
        _check_scenario_e_z(params, resolve_params(preset or default_preset_name(model),
                                                   None, None), scenario or [default_sc])
        from mtbctl.progress import progress_bar

        with progress_bar(f"evaluate {model}", enabled=not json_) as cb:
            runs = evaluate_many(names, scenario or [default_sc], model, params,
                                 progress=cb, sample_time=sample_time or 1e-3,
                                 noise=noise, seed=seed, integrator=integrator,
                                 **({"loop_sources": True} if loop_sources else {}))
        if plot is not None:
            _runs_plot(runs, plot)
        data = {"runs": [r.summary() for r in runs]}

        def show(_):
            from mtbctl.tables import Col, print_table

            cols = [Col("scenario", "scenario", numeric=False),
                    Col("controller", "controller", numeric=False),
                    Col("F_B_vib_rms", "vib RMS", "N"), Col("F_B_vib_pp", "vib p-p", "N"),
                    Col("F_B_eq", "F_B,eq", "N"), Col("stop_contact_lost_s", "lost", "s"),
                    Col("u_min", "u min", "V"), Col("u_max", "u max", "V"),
                    Col("saturated_s", "sat", "s"), Col("closed_loop_max_re", "max Re", "1/s"),
                    Col("baseline_F_B_vib_rms", "base vib RMS", "N"),
                    Col("baseline_F_B_eq", "base F_B,eq", "N")]
            print_table(console, cols, metrics_table(runs), title=f"evaluation on {model}",
                        wide=wide)

        emit(data, json_, show)

    @app.command("export")
    def export_cmd(
        out: Annotated[Path, typer.Option("--out", help="Target file (.json, .mat, .h).",
                                          callback=output_file())],
        controller: Annotated[str, typer.Option(
            "--controller", "-c", help="lqr, lqg or scheduled (design options below), or "
            "any controller of `mtbctl evaluate` (e.g. lqr-pressure-hp, "
            "design-d3+lqr-voltage-hp) designed at --scenario's design point.")] = "lqr",
        fmt: Annotated[str | None, typer.Option(
            "--format", help="json, mat or c (default from the suffix).")] = None,
        from_: Annotated[Path | None, typer.Option(
            "--from", help="Convert this JSON export instead of designing.",
            callback=input_file)] = None,
        policy: Annotated[Path | None, typer.Option(
            "--policy", help="Export this RL policy (policy.json/.npz) as a controller.",
            callback=input_file)] = None,
        scenario: Annotated[str | None, typer.Option(
            "--scenario", help="Design point of an evaluate controller (default nominal, "
            "frame-brake-ez045 on four-magnet).")] = None,
        loop_sources: Annotated[bool, typer.Option(
            "--loop-sources", help="four-magnet: one DC converter per electrical loop.")
        ] = False,
        force: ForceOpt = False,
        model: ModelOpt = "single",
        preset: Annotated[str | None, typer.Option(
            "--preset", help="Parameter preset; default thesis-ch4 (thesis-ch5-lever4 on "
            "four-magnet-lever*, thesis-ch5-frame on four-magnet).")] = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        inputs: InputsOpt = "voltage",
        sample_time: TsOpt = 1e-3,
        rel: RelOpt = 10.0,
        measure: MeasureOpt = None,
        actuation: ActuationOpt = "both",
        json_: JsonOpt = False,
    ) -> None:
        """Export controller gains with metadata as JSON, MATLAB .mat or C header."""
        from controllers.export import EXPORT_FORMATS, export_controller, load_json

        if out.exists() and not force:
            raise FileExistsError(f"{out} exists; pass --force to overwrite it")
        if fmt is not None and fmt not in EXPORT_FORMATS:
            raise unknown_choice("--format", fmt, EXPORT_FORMATS, error=ParameterError)
        if fmt is None and out.suffix.lower() not in (".json", ".mat", ".h"):
            raise ParameterError(f"--out {out}: the suffix {out.suffix or '(none)'!r} names no "
                                 "format; use .json, .mat or .h, or --format json|mat|c")
        if from_ is not None:
            with about(("--from", str(from_))):
                ctrl = load_json(from_)
        elif policy is not None:
            from controllers.rl.policy import load_policy_controller

            with about(("--policy", str(policy))):
                ctrl = load_policy_controller(policy)
        elif controller not in ("lqr", "lqg", "scheduled"):
            from controllers.catalogue import (
                default_preset_name,
                design_controller,
                split_combination,
            )
            from controllers.scenarios import FRAME_MODELS

            preset = preset or default_preset_name(model)
            params = resolve_params(preset, set_, config, speed_kmh, mu_level)
            passive, active = split_combination(controller)
            if active is None:
                raise typer.BadParameter(f"--controller {controller!r} is a passive design "
                                         "(no gains to export)")
            sc = scenario or ("frame-brake-ez045" if model in FRAME_MODELS else "nominal")
            ctrl, _, _ = design_controller(active, model, params, sc, sample_time or 1e-3,
                                           passive[7:] if passive else "original",
                                           loop_sources)
        else:
            from controllers.catalogue import default_preset_name

            preset = preset or default_preset_name(model)
            params = resolve_params(preset, set_, config, speed_kmh, mu_level)
            ctrl, _ = _design(controller, model, params, preset, inputs,
                              sample_time or None, rel, measure, actuation)
        path = export_controller(ctrl, out, fmt, force)
        data = {"written": str(path), "name": ctrl.name, "kind": ctrl.kind,
                "format": fmt or path.suffix.lstrip(".")}
        emit(data, json_, lambda d: console.print(f"wrote {d['written']} ({d['kind']})"))
