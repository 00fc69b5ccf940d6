"""``mtbctl study``: run declarative parameter studies, resume them, report on them.

- ``mtbctl study run STUDY.toml [--out DIR] [--workers N] [--scheduler ADDR | --dask-local N]``
- ``mtbctl study report DIR`` (from the store alone)
- ``mtbctl study status DIR``
- ``mtbctl study check STUDY.toml`` (validate and count points, run nothing)
- ``mtbctl study analyses`` (registered analyses and their options)

``--json`` prints stable keys: ``run`` gives the :class:`~mtbctl.study.runner.RunSummary`
fields; ``status`` gives ``study_hash``, ``name``, ``n_points``, ``stored_points``,
``failed_points``, ``n_chunks``, ``stored_chunks``, ``runs``, ``problems``; ``check`` gives
``name``, ``study_hash``, ``n_points``, ``n_chunks``, ``axes`` (name -> number of values),
``combos``; ``report`` gives ``markdown``, ``html``, ``csv``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated

import typer

from mtbctl.common import JsonOpt, WideOpt, console, emit, err_console
from mtbctl.study.errors import StudyError
from mtbctl.validate import ForceOpt, count, output_dir

__all__ = ["register"]

study_app = typer.Typer(help="Declarative parameter studies: run, resume, report.",
                        no_args_is_help=True)



@study_app.command("run")
def run_cmd(
    study_file: Annotated[Path, typer.Argument(help="Study file (TOML).")],
    out: Annotated[Path | None, typer.Option(
        "--out", help="Study folder (default: studies/<study name>).",
        callback=output_dir)] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", help="Local worker processes (0: in this process; default: CPUs).",
        callback=count(0, 1024))] = None,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Dask scheduler address (tcp://host:8786).")] = None,
    dask_local: Annotated[int | None, typer.Option(
        "--dask-local", help="Start a Dask LocalCluster with N workers.",
        callback=count(1, 1024))] = None,
    report: Annotated[bool, typer.Option(
        "--report/--no-report", help="Build the report when the run finishes.")] = True,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    force: ForceOpt = False,
    json_: JsonOpt = False,
    wide: WideOpt = False,
) -> None:
    """Run a study (resuming whatever its folder already holds)."""
    from mtbctl.study.executors import SerialExecutor, make_executor
    from mtbctl.study.report import build_report
    from mtbctl.study.runner import pending_points, run_study
    from mtbctl.study.spec import load_study

    study = load_study(study_file)
    out = out or Path("studies") / study.name
    try:
        # nothing left to compute: do not start workers or a cluster
        executor = (make_executor(workers, scheduler, dask_local)
                    if pending_points(study, out) else SerialExecutor())
    except ValueError as exc:
        raise StudyError(str(exc)) from None
    try:
        with executor:
            summary = run_study(study, out, executor, progress=not quiet,
                                console=err_console)
    except KeyboardInterrupt:
        err_console.print(f"[yellow]interrupted:[/] finished chunks are stored in {out}; "
                          "rerun the same command to resume")
        raise typer.Exit(130) from None
    data = dataclasses.asdict(summary)
    if report:
        paths = build_report(out)
        data["report"] = {"markdown": str(paths.markdown), "html": str(paths.html),
                          "csv": str(paths.csv)}

    def show(d):
        from mtbctl.tables import Col, print_table

        rows = [{"item": k, "value": d[k]} for k in (
            "study_hash", "executor", "n_points", "computed_points", "skipped_chunks",
            "failed_points")]
        if "report" in d:
            rows.append({"item": "report", "value": d["report"]["html"]})
        print_table(console, [Col("item", "item", numeric=False), Col("value", "value")],
                    rows, wide=wide, title=f"study {study.name} -> {d['out_dir']}")

    emit(data, json_, show)


@study_app.command("report")
def report_cmd(
    study_dir: Annotated[Path, typer.Argument(help="Study folder (holds study.sqlite).")],
    out: Annotated[Path | None, typer.Option(
        "--out", help="Report folder (default DIR/report).", callback=output_dir)] = None,
    force: ForceOpt = False,
    json_: JsonOpt = False,
) -> None:
    """Build the Markdown + HTML report from the store alone."""
    from mtbctl.study.report import build_report

    paths = build_report(study_dir, out)
    data = {"markdown": str(paths.markdown), "html": str(paths.html), "csv": str(paths.csv)}
    emit(data, json_, lambda d: console.print(
        f"report: {d['markdown']}, {d['html']} (points: {d['csv']})"))


@study_app.command("status")
def status_cmd(
    study_dir: Annotated[Path, typer.Argument(help="Study folder (holds study.sqlite).")],
    json_: JsonOpt = False,
    wide: WideOpt = False,
) -> None:
    """Show how much of a study is stored, its runs and any store problems."""
    from mtbctl.study.store import StudyStore

    with StudyStore.open_existing(study_dir) as store:
        meta = store.meta()
        failed = store.conn.execute(
            "SELECT COUNT(*) FROM points WHERE status != 'ok'").fetchone()[0]
        data = {
            "study_hash": meta["study_hash"], "name": meta.get("name", ""),
            "n_points": int(meta["n_points"]), "stored_points": store.count("points"),
            "failed_points": int(failed), "n_chunks": int(meta["n_chunks"]),
            "stored_chunks": store.count("chunks"), "runs": store.runs(),
            "problems": store.integrity_problems(),
        }

    def show(d):
        console.print(f"study {d['name']} ({d['study_hash'][:12]}): {d['stored_points']}/"
                      f"{d['n_points']} points, {d['stored_chunks']}/{d['n_chunks']} chunks, "
                      f"{d['failed_points']} failed")
        from mtbctl.tables import Col, print_table

        cols = [Col("run_id", "run"), Col("executor", "executor", numeric=False),
                Col("n_points", "points"), Col("status", "status", numeric=False),
                Col("started_at", "started (UTC)", numeric=False)]
        print_table(console, cols, d["runs"], wide=wide, title="runs")
        for p in d["problems"]:
            console.print(f"[red]problem:[/] {p}")

    emit(data, json_, show)


@study_app.command("check")
def check_cmd(
    study_file: Annotated[Path, typer.Argument(help="Study file (TOML).")],
    json_: JsonOpt = False,
) -> None:
    """Validate a study file and show its size without running it."""
    from mtbctl.study.spec import load_study

    s = load_study(study_file)
    data = {"name": s.name, "study_hash": s.hash, "n_points": s.n_points,
            "n_chunks": s.n_chunks, "axes": {a.name: len(a.values) for a in s.axes},
            "combos": [list(c) for c in s.combos()]}
    emit(data, json_, lambda d: console.print(
        f"study {d['name']}: {d['n_points']} points in {d['n_chunks']} chunks; axes "
        + ", ".join(f"{k} x{n}" for k, n in d["axes"].items())
        + f"; {len(d['combos'])} model/design/controller/scenario combinations"))


@study_app.command("analyses")
def analyses_cmd(json_: JsonOpt = False, wide: WideOpt = False) -> None:
    """List the registered analyses and their options."""
    from mtbctl.study.catalogue import ANALYSES

    data = {a.name: {"description": a.description, "options": dict(a.options),
                     "needs": sorted(a.needs)} for a in ANALYSES.values()}

    def show(d):
        from mtbctl.tables import Col, print_table

        cols = [Col("name", "analysis", numeric=False),
                Col("options", "options", numeric=False),
                Col("description", "description", numeric=False)]
        rows = [{"name": name, "description": v["description"],
                 "options": ", ".join(f"{k}={o!r}" for k, o in v["options"].items())}
                for name, v in d.items()]
        print_table(console, cols, rows, wide=wide, title="study analyses")

    emit(data, json_, show)


def register(app: typer.Typer) -> None:
    """Add the ``study`` command group to ``app``."""
    app.add_typer(study_app, name="study")
