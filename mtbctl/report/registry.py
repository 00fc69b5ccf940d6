"""Report sections: a registry that the demo (and later studies) assemble into Markdown.

A section is a function ``run(ctx) -> SectionResult`` registered under a key with
:func:`register_section`. Modules that define sections are listed in
:data:`SECTION_MODULES` and imported on first use, so colleagues add a time-domain,
four-magnet or active-control section by writing a module and appending its name.
:func:`build_report` runs the sections in order with a progress bar and writes
``report.md`` atomically beside the PNG and CSV files the sections wrote, and the same
report as one self-contained ``report.html`` (mtbctl/report/html.py).
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from plant.atomic_io import atomic_write_text
from plant.params import BrakeParams

__all__ = [
    "COMPARISON_KINDS",
    "SECTIONS",
    "SECTION_MODULES",
    "Comparison",
    "ReportContext",
    "Section",
    "SectionResult",
    "build_report",
    "register_section",
    "render_report",
    "run_sections",
    "write_csv",
]

SECTION_MODULES: list[str] = [
    "mtbctl.report.ch4",
    "mtbctl.report.timedomain",
    "mtbctl.report.lever4",
    "mtbctl.report.frame",
    "mtbctl.report.control",
    "mtbctl.report.lever4_control",
    "mtbctl.report.frame_active",
    "mtbctl.report.views",
    "mtbctl.report.rl",
    "mtbctl.report.envelope",
]
"""Modules whose import registers report sections."""


COMPARISON_KINDS: dict[str, str] = {
    "thesis": "thesis",
    "model": "expected",
    "control": "target",
}
"""Kinds of comparison and the heading of their reference column: ``thesis`` items
reproduce a statement or number of the thesis; ``model`` items check a documented
property of the models that the thesis does not state (docs/model_notes.md);
``control`` items judge the active
control and RL results (beyond the thesis) against the project's own targets and
expectations (docs/model_notes.md, "Active control")."""


@dataclass(frozen=True)
class Comparison:
    """One result beside its reference: a thesis value, or (``kind="control"``) a
    project target for active control that the thesis does not give."""

    quantity: str
    model: str
    thesis: str
    source: str
    verdict: str = ""
    kind: str = "thesis"

    def __post_init__(self) -> None:
        if self.kind not in COMPARISON_KINDS:
            raise ValueError(f"comparison kind {self.kind!r}; expected one of "
                             f"{', '.join(COMPARISON_KINDS)}")


@dataclass
class SectionResult:
    """What a section produced: Markdown body, files, comparisons."""

    title: str
    markdown: str = ""
    figures: list[Path] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    comparisons: list[Comparison] = field(default_factory=list)


@dataclass(frozen=True)
class ReportContext:
    """Inputs of every section: output directory and base parameter set."""

    out: Path
    params: BrakeParams = field(default_factory=BrakeParams)
    resolution: float = 1.0
    """Scale factor on grid sizes (tests use < 1 for speed)."""
    options: dict = field(default_factory=dict)
    """Section-specific switches, e.g. ``{"with_rl": True}`` (section ``rl``)."""

    def n(self, base: int, minimum: int = 11) -> int:
        """Grid size ``base`` scaled by :attr:`resolution`."""
        return max(minimum, round(base * self.resolution))


@dataclass(frozen=True)
class Section:
    """A registered report section."""

    key: str
    title: str
    order: float
    run: Callable[[ReportContext], SectionResult]


SECTIONS: dict[str, Section] = {}
"""Registered sections by key."""


def register_section(key: str, title: str, order: float) -> Callable:
    """Decorator registering ``run(ctx) -> SectionResult`` as a report section."""

    def deco(fn):
        SECTIONS[key] = Section(key, title, order, fn)
        return fn

    return deco


def load_sections() -> list[Section]:
    """Import :data:`SECTION_MODULES` and return the sections in order."""
    for mod in SECTION_MODULES:
        importlib.import_module(mod)
    return sorted(SECTIONS.values(), key=lambda s: s.order)


def write_csv(path: Path, header: Sequence[str], columns: Sequence) -> Path:
    """Write columns of equal length as CSV, atomically."""
    import numpy as np

    cols = [np.asarray(c) for c in columns]
    lines = [",".join(header)]
    for row in zip(*cols):
        lines.append(",".join(f"{float(v):.10g}" if not isinstance(v, str) else v
                              for v in row))
    return atomic_write_text(path, "\n".join(lines) + "\n")


def _comparison_table(comps: list[Comparison]) -> str:
    """One Markdown table per kind present (thesis items first)."""
    parts = []
    for kind, ref in COMPARISON_KINDS.items():
        mine = [c for c in comps if c.kind == kind]
        if not mine:
            continue
        rows = [f"| quantity | this model | {ref} | source | verdict |",
                "|---|---|---|---|---|"]
        rows += [f"| {c.quantity} | {c.model} | {c.thesis} | {c.source} | {c.verdict} |"
                 for c in mine]
        parts.append("\n".join(rows) + "\n")
    return "\n".join(parts)


def run_sections(
    ctx: ReportContext,
    keys: Sequence[str] | None = None,
    progress: bool = True,
) -> list[tuple[Section, SectionResult, float]]:
    """Run the sections (all, or ``keys``) with a progress bar.

    Returns
    -------
    list of (Section, SectionResult, seconds)
    """
    from rich.progress import Progress

    from mtbctl.common import err_console

    sections = load_sections()
    if keys is not None:
        unknown = sorted(set(keys) - {s.key for s in sections})
        if unknown:
            from plant.errors import ParameterError

            raise ParameterError(
                f"unknown report section(s) {unknown}; available: "
                f"{', '.join(s.key for s in sections)}"
            )
        sections = [s for s in sections if s.key in keys]
    ctx.out.mkdir(parents=True, exist_ok=True)
    results: list[tuple[Section, SectionResult, float]] = []
    with Progress(console=err_console, disable=not progress, transient=True) as prog:
        task = prog.add_task("report", total=len(sections))
        for sec in sections:
            prog.update(task, description=sec.title)
            t0 = time.perf_counter()
            res = sec.run(ctx)
            results.append((sec, res, time.perf_counter() - t0))
            prog.advance(task)
    return results


def render_report(
    ctx: ReportContext,
    results: Sequence[tuple[Section, SectionResult, float]],
    title: str = "mtbctl report: the magnetic track brake, thesis chapters 4-6 and beyond",
    appendix: str = "",
) -> str:
    """Markdown of a report: summary table of every comparison, then the sections."""
    parts = [f"# {title}\n",
             f"Parameters: preset thesis-ch4 with overrides `{_overrides(ctx.params)}` "
             "(sections on the four-magnet models use their own presets, named in the "
             "section).\n"]
    summary = [c for _, r, _ in results for c in r.comparisons]
    thesis = [c for c in summary if c.kind == "thesis"]
    model = [c for c in summary if c.kind == "model"]
    control = [c for c in summary if c.kind == "control"]
    if thesis:
        parts.append("## Summary: thesis vs mtbctl\n")
        parts.append("Every row reproduces a statement or number of the thesis (equation, "
                     "figure or section in the source column).\n")
        parts.append(_comparison_table(thesis))
    if model:
        parts.append("## Summary: model checks (no thesis number)\n")
        parts.append(_comparison_table(model))
    if control:
        parts.append("## Summary: active control and RL (beyond the thesis)\n")
        parts.append("The thesis names active control as future work and gives no numbers "
                     "for it; these rows judge the controllers against the project's own "
                     "targets (docs/model_notes.md, \"Active control\").\n")
        parts.append(_comparison_table(control))
    for _sec, res, dt in results:
        parts.append(f"## {res.title}\n")
        parts.append(res.markdown.strip() + "\n")
        parts.append(_comparison_table(res.comparisons))
        for fig in res.figures:
            parts.append(f"![{fig.stem}]({fig.name})\n")
        if res.files:
            parts.append("Data: " + ", ".join(f"[{f.name}]({f.name})" for f in res.files) + "\n")
        parts.append(f"<sub>computed in {dt:.2f} s</sub>\n")
    if appendix:
        parts.append(appendix.strip() + "\n")
    return "\n".join(parts)


def build_report(
    ctx: ReportContext,
    keys: Sequence[str] | None = None,
    progress: bool = True,
) -> Path:
    """Run the sections (all, or ``keys``) and write ``ctx.out / "report.md"`` and its
    self-contained HTML version ``report.html`` (figures embedded).

    Returns the path of the Markdown report.
    """
    from mtbctl.report.html import write_html_report

    results = run_sections(ctx, keys, progress)
    path = atomic_write_text(ctx.out / "report.md", render_report(ctx, results))
    write_html_report(path)
    return path


def _overrides(params: BrakeParams) -> str:
    base = BrakeParams().to_dict()
    diff = {k: v for k, v in params.to_dict().items() if base[k] != v}
    return ", ".join(f"{k}={v}" for k, v in diff.items()) or "none"
