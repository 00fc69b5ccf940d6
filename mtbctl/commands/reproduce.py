"""``mtbctl reproduce``: every thesis reproduction in one "thesis vs mtbctl" report.

Runs all registered report sections (chapter 4 linear analysis, time domain and energy,
four-magnet lever and frame models of chapters 5-6, active control) at report
resolution and writes ``thesis-vs-mtbctl.md``: one table of every reproduced number
beside the thesis' own value and the verdict (with the deviation where the thesis
prints a number), the sections with their figures, and the documented interpretation
notes (how ambiguous or misprinted equations are read).
"""

from __future__ import annotations

import re
import time
from importlib import resources

import typer

from mtbctl.commands.demo import (
    QuietOpt,
    ResolutionOpt,
    SectionOpt,
    check_sections,
    report_context,
)
from mtbctl.common import (
    ConfigOpt,
    JsonOpt,
    OutOpt,
    PresetOpt,
    SetOpt,
    console,
    emit,
)
from mtbctl.report.registry import render_report, run_sections
from mtbctl.validate import ForceOpt, check_earlier_run
from plant.atomic_io import atomic_write_json, atomic_write_text

__all__ = ["interpretation_notes", "register"]

_NOT_REPRODUCED = re.compile(r"\bnot reproduced\b", re.IGNORECASE)


def interpretation_notes() -> str:
    """The interpretation notes shipped with the package (Markdown)."""
    return resources.files("mtbctl.report").joinpath("interpretation.md").read_text("utf-8")


def register(app: typer.Typer) -> None:
    """Add the ``reproduce`` command to ``app``."""

    @app.command("reproduce")
    def reproduce_cmd(
        out: OutOpt = None,
        preset: PresetOpt = "thesis-ch4",
        set_: SetOpt = None,
        config: ConfigOpt = None,
        section: SectionOpt = None,
        resolution: ResolutionOpt = 1.0,
        quiet: QuietOpt = False,
        force: ForceOpt = False,
        json_: JsonOpt = False,
    ) -> None:
        """Run every thesis reproduction and write the "thesis vs mtbctl" report.

        Output (default mtbctl-reproduce/): thesis-vs-mtbctl.md, comparisons.json and the
        PNG/CSV files of each section.
        """
        check_sections(section)
        ctx = report_context(out, "mtbctl-reproduce", preset, set_, config, resolution)
        check_earlier_run(ctx.out, ("thesis-vs-mtbctl.md", "comparisons.json"))
        out_dir = ctx.out
        t0 = time.perf_counter()
        results = run_sections(ctx, section, progress=not quiet and not json_)
        appendix = "## Interpretation notes\n\n" + interpretation_notes()
        text = render_report(ctx, results, title="Thesis vs mtbctl", appendix=appendix)
        report = atomic_write_text(out_dir / "thesis-vs-mtbctl.md", text)
        comps = [
            {"section": sec.key, "quantity": c.quantity, "model": c.model,
             "thesis": c.thesis, "source": c.source, "verdict": c.verdict}
            for sec, res, _ in results for c in res.comparisons
        ]
        data = {
            "report": str(report),
            "wall_time_s": time.perf_counter() - t0,
            "sections": {sec.key: dt for sec, _, dt in results},
            "comparisons": comps,
        }
        atomic_write_json(out_dir / "comparisons.json", data)

        def show(d):
            bad = [c for c in d["comparisons"] if _NOT_REPRODUCED.search(c["verdict"])]
            console.print(
                f"wrote [bold]{d['report']}[/] ({len(d['sections'])} sections, "
                f"{len(d['comparisons'])} comparisons, {len(bad)} not reproduced) in "
                f"{d['wall_time_s']:.0f} s"
            )
            for c in bad:
                console.print(f"  [yellow]not reproduced[/]: {c['quantity']} "
                              f"({c['source']}): {c['model']} vs {c['thesis']}")

        emit(data, json_, show)
