"""``mtbctl eig | boundary | rootlocus | map``: linear stability analysis (thesis ch. 4).

Every command takes the common options (``--model``, ``--preset``, ``--set``,
``--config``, ``--design``, ``--speed-kmh``, ``--mu-level``, ``--json``, ``--plot``);
the JSON output is the ``as_dict()`` of the Python result objects (documented in
docs/stability.md), so the CLI and the API cannot disagree.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from mtbctl.common import (
    ConfigOpt,
    DesignOpt,
    JsonOpt,
    ModelOpt,
    MuLevelOpt,
    OutOpt,
    PlotOpt,
    PresetOpt,
    SetOpt,
    SpeedOpt,
    console,
    emit,
    err_console,
    resolve_plant,
)
from mtbctl.validate import ForceOpt, about, count, interval
from plant.atomic_io import atomic_write_json, atomic_write_text
from plant.errors import ParameterError
from plant.model_info import is_frame
from plant.validation import check_count, check_memory
from plant.validity import validity_record

__all__ = ["register"]

RangeOpt = Annotated[
    tuple[float, float], typer.Option("--range", help="LO HI of the swept parameter.",
                                      callback=interval())
]
ParamOpt = Annotated[str, typer.Option("--param", "-p", help="Parameter to sweep (field, "
                                       "d_rot or cx_ratio).")]


def _check_n(n: int, name: str, lo: int = 2) -> None:
    check_count(name, n, lo)


def eig_data(model, params) -> dict:
    """The ``mtbctl eig`` JSON document for ``model`` and ``params``."""
    from plant.stability import analyse

    rep = analyse(model, params)
    data = rep.as_dict()
    if is_frame(model):
        _frame_labels(model, rep, data)
    return data


def _frame_labels(model, rep, data: dict) -> None:
    """Label the frame model's eigenvalues from its mode shapes, as ``mtbctl modes`` does
    (plant.frame.linear_modes.frame_modes: lateral, asym1, sym1, asym2, ... by the magnets'
    own-side lateral pattern), instead of the lever models' sign-pattern projection."""
    import numpy as np

    from plant.frame.linear_modes import frame_modes

    modes = frame_modes(model, rep.op, A=rep.A)
    lam = np.array([complex(m.re, m.im) for m in modes])
    for e in data["eigenvalues"]:
        z = complex(e["re"], abs(e["im"]))
        k = int(np.argmin(np.abs(lam - z)))
        e["label"] = modes[k].label
    data["label_method"] = "frame mode shapes (as mtbctl modes)"


def boundary_data(model, params, param, lo, hi, criterion, n_scan=201):
    """The ``mtbctl boundary`` JSON document and the Border object."""
    from plant.borders import find_borders

    with about(("--param", param), ("--criterion", criterion)):
        b = find_borders(model, params, param, lo, hi, criterion, n_scan=n_scan)
    return b.as_dict(), b


def _write_json(out: Path | None, name: str, data: dict) -> None:
    if out is not None:
        atomic_write_json(Path(out) / name, data)


def _progress_cb(total: int, enabled: bool):
    """A rich progress bar on stderr; returns (context, callback)."""
    prog = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn(
        "{task.completed}/{task.total} points"), TimeRemainingColumn(), console=err_console,
        disable=not enabled, transient=True)
    task = prog.add_task("stability map", total=total)
    def callback(done: float, total: float, label: str = "") -> None:
        prog.update(task, completed=done, total=total)

    return prog, callback


def register(app: typer.Typer) -> None:
    """Add ``eig``, ``boundary``, ``rootlocus`` and ``map`` to ``app``."""

    @app.command("eig")
    def eig_cmd(
        model: ModelOpt = "single",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        design: DesignOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        out: OutOpt = None,
        force: ForceOpt = False,
        decompose: Annotated[bool, typer.Option(
            "--decompose", help="Also split the linearisation into quarter models per "
            "sign pattern (multi-magnet models; JSON key 'decomposition').")] = False,
    ) -> None:
        """Steady state, labelled eigenvalues, thesis coefficients and criteria.

        ``--out DIR`` also writes eig.json there.
        """
        m, p = resolve_plant(model, preset, set_, config, design, speed_kmh, mu_level)
        data = eig_data(m, p)
        data.update(validity_record(list(data["steady_state"]),
                                    list(data["steady_state"].values())))
        if decompose:
            from mtbctl.decompose import decomposition_payload

            data["decomposition"] = decomposition_payload(m, p)
        _write_json(out, "eig.json", data)
        if plot is not None:
            from mtbctl.report.plots import plot_roots

            plot_roots(data["eigenvalues"], f"roots of the {model} model", plot)

        def show(d):
            from mtbctl.tables import Col, print_table

            # one row per pair (Im >= 0); the conjugate adds nothing
            rows = [e for e in d["eigenvalues"] if e["im"] >= 0]
            print_table(console, [Col("re", "Re", "1/s"), Col("im", "Im", "1/s"),
                                  Col("freq_hz", "f", "Hz"), Col("damping_ratio", "ζ"),
                                  Col("label", "label", numeric=False)], rows,
                        title=f"eigenvalues ({model}, labels: {d['label_method']}; one row "
                              "per conjugate pair)")
            t2 = Table(title="steady state, coefficients, criteria")
            t2.add_column("name")
            t2.add_column("value")
            for k, v in d["steady_state"].items():
                t2.add_row(k, f"{v:.6g}")
            for k, v in d["coefficients"].items():
                t2.add_row(k, f"{v:.6g}")
            for k, v in d["criteria"].items():
                t2.add_row(f"criterion {k}", f"{v:.6g} ({'ok' if v > 0 else 'violated'})")
            hz = d["hurwitz"]
            m = hz["finite_order"]
            t2.add_row("Hurwitz minors", ", ".join(f"{h:.3g}" for h in hz["values"][:m]))
            if m < len(hz["sign"]):
                rest = hz["sign"][m:]
                t2.add_row(f"Hurwitz minors H_{m + 1}..H_{len(hz['sign'])}",
                           f"beyond float range; log10|H| up to {max(hz['log10_abs']):.4g}, "
                           f"{sum(v > 0 for v in rest)} positive, "
                           f"{sum(v < 0 for v in rest)} negative, "
                           f"{sum(v == 0 for v in rest)} zero")
            t2.add_row("Stodola", str(d["stodola"]))
            t2.add_row("stable", f"[bold]{d['stable']}[/]")
            console.print(t2)
            if "decomposition" in d:
                from mtbctl.decompose import show_decomposition

                show_decomposition(d["decomposition"])

        emit(data, json_, show)

    @app.command("boundary")
    def boundary_cmd(
        param: ParamOpt,
        range_: RangeOpt,
        criterion: Annotated[str, typer.Option(
            "--criterion", "-c",
            help="oscillatory, monotone, a22, max-re or mode:<pattern> (e.g. "
                 "mode:symmetric, mode:asymmetric).")] = "oscillatory",
        n_scan: Annotated[int, typer.Option("--n-scan", help="Scan points.",
                                            callback=count(3))] = 201,
        model: ModelOpt = "single",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        design: DesignOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        out: OutOpt = None,
        force: ForceOpt = False,
    ) -> None:
        """Stability borders along one parameter (bracket + brentq on a criterion).

        ``--out DIR`` also writes boundary.json there.
        """
        _check_n(n_scan, "--n-scan", 3)
        m, p = resolve_plant(model, preset, set_, config, design, speed_kmh, mu_level)
        data, border = boundary_data(m, p, param, range_[0], range_[1], criterion, n_scan)
        _write_json(out, "boundary.json", data)
        if plot is not None:
            from mtbctl.report.plots import plot_border

            plot_border(border, plot, f"{criterion} along {param} ({model})")

        def show(d):
            t = Table(title=f"borders of {criterion} along {param} in {d['range']} ({model})")
            t.add_column(param)
            t.add_column("direction (increasing)")
            for c, s in zip(d["crossings"], d["directions"]):
                t.add_row(f"{c:.8g}", s)
            if not d["crossings"]:
                t.add_row("none", "criterion keeps its sign")
            console.print(t)

        emit(data, json_, show)

    @app.command("rootlocus")
    def rootlocus_cmd(
        param: ParamOpt,
        range_: RangeOpt,
        n: Annotated[int, typer.Option("--n", help="Number of parameter values.",
                                       callback=count(2))] = 101,
        model: ModelOpt = "single",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        design: DesignOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        out: OutOpt = None,
        force: ForceOpt = False,
    ) -> None:
        """Root locus over one parameter with continuous, labelled tracks.

        ``--out DIR`` also writes rootlocus.json there.
        """
        from plant.rootlocus import root_locus

        _check_n(n, "--n")
        lo, hi = range_
        if not lo < hi:
            raise ParameterError(f"--range needs LO < HI, got {lo} {hi}")
        m, p = resolve_plant(model, preset, set_, config, design, speed_kmh, mu_level)
        check_memory(f"--n {n}", float(n) * (m.n_states * 4 + 8), 8.0, "values")
        with about(("--param", param)):
            locus = root_locus(m, p, param, np.linspace(lo, hi, n))
        data = locus.as_dict()
        _write_json(out, "rootlocus.json", data)
        if plot is not None:
            from mtbctl.report.plots import plot_rootlocus

            plot_rootlocus(locus, plot, f"root locus over {param} ({model})")

        def show(d):
            t = Table(title=f"root locus over {param} ({model}): first and last values")
            for c in ("track", "pattern", f"λ at {param}={lo:g}", f"λ at {param}={hi:g}"):
                t.add_column(c)
            for j, tr in enumerate(d["tracks"]):
                t.add_row(str(j), tr["pattern"], f"{tr['re'][0]:.4g}{tr['im'][0]:+.4g}j",
                          f"{tr['re'][-1]:.4g}{tr['im'][-1]:+.4g}j")
            console.print(t)

        emit(data, json_, show)

    @app.command("map")
    def map_cmd(
        x: Annotated[str, typer.Option("--x", help="Parameter on the horizontal axis.")],
        x_range: Annotated[tuple[float, float], typer.Option("--x-range", help="LO HI.",
                                                             callback=interval())],
        y: Annotated[str, typer.Option("--y", help="Parameter on the vertical axis.")] = "k_mu",
        y_range: Annotated[tuple[float, float], typer.Option(
            "--y-range", help="LO HI.", callback=interval())] = (-0.1, 0.05),
        nx: Annotated[int, typer.Option("--nx", help="Points along x.",
                                        callback=count(2))] = 101,
        ny: Annotated[int, typer.Option("--ny", help="Points along y.",
                                        callback=count(2))] = 101,
        model: ModelOpt = "single",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        design: DesignOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        out: OutOpt = None,
        force: ForceOpt = False,
    ) -> None:
        """Stability map over two parameters (vectorised; progress bar on large maps).

        ``--out DIR`` writes map.csv (x, y, max_re, stable) and map.json there.
        """
        from plant.maps import stability_map

        _check_n(nx, "--nx")
        _check_n(ny, "--ny")
        for name, (lo, hi) in (("--x-range", x_range), ("--y-range", y_range)):
            if not lo < hi:
                raise ParameterError(f"{name} needs LO < HI, got {lo} {hi}")
        m, p = resolve_plant(model, preset, set_, config, design, speed_kmh, mu_level)
        total = nx * ny
        # per point: the map's arrays plus the largest chunk's Jacobians and eigenvalues
        check_memory(f"--nx {nx} x --ny {ny}", float(nx) * float(ny), 8.0 * (8 + 2 * m.n_states),
                     "grid points")
        prog, cb = _progress_cb(total, enabled=total >= 20_000 and not json_)
        with prog:
            with about(("--x", x), ("--y", y)):
                smap = stability_map(m, p, (x, np.linspace(*x_range, nx)),
                                     (y, np.linspace(*y_range, ny)), progress=cb,
                                     chunk=max(5_000, total // 20))
        data = smap.as_dict()
        if plot is not None:
            from mtbctl.report.plots import plot_map

            plot_map(smap, plot, f"stability map ({model})")
        if out is not None:
            X, Y = np.meshgrid(smap.x, smap.y)
            # no steady state: max_re nan, stable empty
            rows = ["x,y,max_re,stable"] + [
                f"{a:.10g},{b:.10g},{c:.10g},{int(s) if k else ''}"
                for a, b, c, s, k in zip(X.ravel(), Y.ravel(), smap.max_re.ravel(),
                                         smap.stable.ravel(), smap.ok.ravel())
            ]
            atomic_write_text(Path(out) / "map.csv", "\n".join(rows) + "\n")
            _write_json(out, "map.json", data)

        def show(d):
            t = Table(title=f"stability map {y} vs {x} ({model}, {ny}x{nx})")
            t.add_column(x)
            t.add_column(f"border {y} (max Re λ = 0)")
            bys = smap.border_y()
            step = max(1, nx // 10)
            for j in range(0, nx, step):
                t.add_row(f"{smap.x[j]:.4g}", "none" if np.isnan(bys[j]) else f"{bys[j]:.5g}")
            console.print(t)
            console.print(f"stable share: {d['stable_fraction']:.3f}")
            if d["n_failed"]:
                console.print(f"[yellow]no steady state at {d['n_failed']} of {nx * ny} "
                              "points (left out of the share)[/]")

        emit(data, json_, show)
