"""``mtbctl demo``: the chapter-4 report (Markdown + PNG + CSV) in one command."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mtbctl.common import ConfigOpt, OutOpt, PresetOpt, SetOpt, console, resolve_params
from mtbctl.report.registry import ReportContext, build_report, load_sections

__all__ = ["register"]


def register(app: typer.Typer) -> None:
    """Add the ``demo`` command to ``app``."""

    @app.command("demo")
    def demo_cmd(
        out: OutOpt = None,
        preset: PresetOpt = "thesis-ch4",
        set_: SetOpt = None,
        config: ConfigOpt = None,
        section: Annotated[list[str] | None, typer.Option(
            "--section", help="Run only these report sections (repeatable).")] = None,
        resolution: Annotated[float, typer.Option(
            "--resolution", help="Scale factor on grid sizes (1 = report quality).")] = 1.0,
        quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    ) -> None:
        """Write the chapter-4 report into --out (default mtbctl-out/).

        Roots at C_rot = 1 (Fig. 4.1), criteria and coefficients vs C_rot (Figs. 4.2/4.3),
        the five stability maps of Fig. 4.4, double-magnet root loci and real parts
        (Figs. 4.14/4.16), each beside the thesis value it reproduces.
        """
        from plant.errors import ParameterError

        if not resolution > 0:
            raise ParameterError(f"--resolution must be > 0, got {resolution}")
        params = resolve_params(preset, set_, config)
        out_dir = Path(out) if out is not None else Path("mtbctl-out")
        ctx = ReportContext(out=out_dir, params=params, resolution=resolution)
        path = build_report(ctx, section, progress=not quiet)
        n = len(section) if section else len(load_sections())
        console.print(f"wrote [bold]{path}[/] ({n} sections) and its figures into {out_dir}/")
