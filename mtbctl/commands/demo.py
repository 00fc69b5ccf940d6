"""``mtbctl demo``: a short tour of mtbctl on the embedded defaults, as one report.

Writes ``report.md`` with its PNG and CSV files into ``--out``: the chapter-4 analysis
(Figs. 4.1-4.4, 4.14, 4.16), the time domain (limit cycle, energy, Hopf, braking), the
four-magnet lever designs, the four-magnet flexible frame model (modes, stability vs
speed, contacts, forces per design), active vs passive damping and the RL policy (the
shipped export in controllers/rl/policies, or trained with ``--with-rl`` if none is found).
Each number stands beside the thesis value it reproduces. No cluster, no training
unless ``--with-rl`` asks for it; about 1 min on 2 cores at ``--resolution 1``
(``--with-rl`` without a policy: ~1.5 min more).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from mtbctl.common import ConfigOpt, OutOpt, PresetOpt, SetOpt, console, resolve_params
from mtbctl.report.registry import ReportContext, build_report, load_sections
from mtbctl.validate import ForceOpt, check_earlier_run, finite
from plant.atomic_io import overwrite_policy
from plant.errors import ParameterError, unknown_choice
from plant.validation import check_finite

__all__ = ["QuietOpt", "ResolutionOpt", "SectionOpt", "check_sections", "register",
           "report_context"]

SectionOpt = Annotated[list[str] | None, typer.Option(
    "--section", help="Run only these report sections (repeatable).")]
ResolutionOpt = Annotated[float, typer.Option(
    "--resolution", help="Scale factor on grid sizes (1 = report quality; at most 10).",
    callback=finite("", 0.0, 10.0, lo_open=True))]
QuietOpt = Annotated[bool, typer.Option("--quiet", help="No progress bar.")]


def report_context(
    out: Path | None,
    default_out: str,
    preset: str | None,
    sets: list[str] | None,
    config: Path | None,
    resolution: float,
    options: dict | None = None,
) -> ReportContext:
    """The report context of ``demo`` and ``reproduce`` from their common options.

    Raises
    ------
    ParameterError
        If ``resolution`` is not positive, or for bad parameter overrides.
    """
    check_finite("--resolution", resolution, "", 0.0, 10.0, lo_open=True)
    params = resolve_params(preset, sets, config)
    out_dir = Path(out) if out is not None else Path(default_out)
    return ReportContext(out=out_dir, params=params, resolution=resolution,
                         options=dict(options or {}))


def check_sections(keys: list[str] | None) -> None:
    """Refuse unknown ``--section`` names before any work."""
    known = [s.key for s in load_sections()]
    bad = [k for k in keys or () if k not in known]
    if bad:
        raise unknown_choice("--section", bad, known, error=ParameterError)


def register(app: typer.Typer) -> None:
    """Add the ``demo`` command to ``app``."""

    @app.command("demo")
    def demo_cmd(
        out: OutOpt = None,
        preset: PresetOpt = "thesis-ch4",
        set_: SetOpt = None,
        config: ConfigOpt = None,
        section: SectionOpt = None,
        resolution: ResolutionOpt = 1.0,
        quiet: QuietOpt = False,
        force: ForceOpt = False,
        with_rl: Annotated[bool, typer.Option(
            "--with-rl", help="If no exported RL policy is found, train a small PPO policy "
            "(~1.5 min) into OUT/rl-policy and evaluate it.")] = False,
    ) -> None:
        """Write the demo report into --out (default mtbctl-out/).

        Chapter 4 (roots, criteria, stability maps, double-magnet root loci), time domain,
        four-magnet lever and flexible-frame designs (modes, stability vs speed, contacts,
        brake force), active vs passive damping and the RL policy vs LQR, each beside the
        thesis value it reproduces. --preset/--set apply to the chapter-4, time-domain,
        control and RL sections; the four-magnet sections use their own presets.
        """
        check_sections(section)
        ctx = report_context(out, "mtbctl-out", preset, set_, config, resolution,
                             {"with_rl": with_rl})
        check_earlier_run(ctx.out, ("report.md",))
        with overwrite_policy(True):  # checked above; sections may rewrite their files
            path = build_report(ctx, section, progress=not quiet)
        n = len(section) if section else len(load_sections())
        console.print(f"wrote [bold]{path}[/] ({n} sections), its figures and the "
                      f"self-contained {path.with_suffix('.html').name} into {ctx.out}/")
