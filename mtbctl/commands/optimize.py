"""``mtbctl optimize``: passive design optimisation over an operating envelope.

See docs/envelope.md. The envelope file (TOML, :mod:`mtbctl.envelope.spec`) gives the
speed x mu (x e_z) grid, the design space and the margin; the command optimises on the
four-magnet lever model, verifies the optimum (and the smallest change) on the flexible
frame, stores every design in the study store of ``--out`` and writes the report.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from mtbctl.common import PLOT_SUFFIXES, JsonOpt, console, emit, err_console
from mtbctl.study.errors import StudyError
from mtbctl.validate import output_file

__all__ = ["register"]



def optimize_cmd(
    envelope_file: Annotated[Path, typer.Argument(help="Envelope file (TOML).")],
    out: Annotated[Path | None, typer.Option(
        "--out", help="Result folder (study store + report; default "
        "studies/<envelope name>).")] = None,
    verify: Annotated[bool, typer.Option(
        "--verify/--no-verify", help="Verify the optimum and the smallest change on the "
        "four-magnet frame model over speed x mu x e_z.")] = True,
    braking: Annotated[bool, typer.Option(
        "--braking/--no-braking", help="Also run the frame braking scenario (43.2 km/h, "
        "stop contact) for the verified designs (about 10-40 s each).")] = False,
    active: Annotated[bool, typer.Option(
        "--active/--no-active", help="Evaluate the active alternatives of [active] over "
        "the envelope (lever model).")] = True,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Also write the Pareto-front plot to this PNG.",
        callback=output_file(PLOT_SUFFIXES))] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    json_: JsonOpt = False,
) -> None:
    """Optimise a passive design over an envelope; Pareto front brake force vs margin."""
    from mtbctl.envelope.optimize import frame_braking_check, optimise_envelope, verify_on_frame
    from mtbctl.envelope.results import (
        plot_front,
        result_payload,
        store_results,
        write_envelope_report,
    )
    from mtbctl.envelope.spec import load_envelope
    from plant.atomic_io import atomic_savefig

    spec = load_envelope(envelope_file)
    out = out or Path("studies") / spec.name
    if (out / "study.sqlite").exists():
        raise StudyError(f"the folder {str(out)!r} already holds results; results are never "
                         "overwritten: use a new --out folder, or delete the old one")
    with Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(),
                  console=err_console, disable=quiet or (json_ and not err_console.is_terminal)
                  ) as bar:
        task = bar.add_task("optimise", total=1.0)

        def progress(msg: str, frac: float) -> None:
            bar.update(task, description=msg, completed=frac)

        result = optimise_envelope(spec, progress)
        verification, brake = {}, {}
        designs = {}
        if result["optimum"] is not None:
            p = result["points"][result["optimum"]]
            designs["optimum"] = (p.theta, p.wiring)
        if result["min_change"]:
            mc = min(result["min_change"], key=lambda q: sum(
                ((q.theta[k] - result["baseline"].theta[k]) /
                 max(spec.variables[k].upper - spec.variables[k].lower, 1e-12)) ** 2
                for k in spec.free))
            designs["min_change"] = (mc.theta, mc.wiring)
        designs["original"] = (result["baseline"].theta, "original")
        if verify:
            for name, (theta, wiring) in designs.items():
                verification[name] = verify_on_frame(spec, theta, wiring, progress, name)
        if braking:
            for name, (theta, wiring) in designs.items():
                if name == "original":
                    continue
                progress(f"frame braking {name}", 0.5)
                brake[name] = frame_braking_check(spec, theta, wiring)
        act = []
        if active:
            from mtbctl.envelope.active import active_alternatives

            act = active_alternatives(spec, progress)
    store_results(out, spec, result, verification)
    paths = write_envelope_report(out, spec, result, verification, brake, act)
    if plot is not None:
        atomic_savefig(plot_front(result, verification), plot, dpi=110)
    data = result_payload(spec, result, verification, brake, act)
    data["out_dir"] = str(out)
    data["report"] = paths

    def show(d):
        t = Table(title=f"envelope {d['envelope']}: brake force vs margin (lever model)")
        for c in ("design", "wiring", "margin", "F_B N", "max Re", "k", "a", "F_cyl"):
            t.add_column(c, justify="right" if c not in ("design", "wiring") else "left")
        b = d["baseline"]

        def row(name, p, m):
            th = p["theta"]
            t.add_row(name, p["wiring"], m, f"{p['F_B_mean']:.0f}", f"{p['max_re']:+.2f}",
                      f"{th['stiffness_factor']:.3f}", f"{th['lever_factor']:.3f}",
                      f"{th['F_cyl']:.0f}")

        row("original", b, "-")
        for i in d["front"]:
            p = d["points"][i]
            row("front", p, f"{p['margin']:g}")
        for p in d["min_change"]:
            row("min change", p, f"{p['margin']:g}")
        console.print(t)
        if d["verification"]:
            v = Table(title="verification on the four-magnet frame (speed x mu x e_z)")
            for c in ("design", "max Re 1/s", "unstable", "asym2 max Re", "F_B mean N"):
                v.add_column(c)
            for k, r in d["verification"].items():
                v.add_row(k, f"{r['max_re']:+.2f}", f"{r['unstable_points']}/{r['n_points']}",
                          f"{r['max_re_asym2']:+.2f}", f"{r['F_B_mean']:.0f}")
            console.print(v)
        if d["active"]:
            a = Table(title="active alternatives over the envelope (lever model)")
            for c in ("controller", "unstable", "max Re 1/s", "effort"):
                a.add_column(c)
            for r in d["active"]:
                a.add_row(r["controller"], f"{r['unstable_points']}/{r['n_points']}",
                          f"{r['max_re']:+.2f}", f"{r['effort']:.3g} {r['effort_unit']}")
            console.print(a)
        console.print(f"report: {d['report']['envelope_html']}")

    emit(data, json_, show)


def register(app: typer.Typer) -> None:
    """Add ``optimize``."""
    app.command("optimize")(optimize_cmd)
