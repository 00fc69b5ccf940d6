"""Shared runner of the chapter-4 figure scripts: one report section, printed comparison."""

from __future__ import annotations

import argparse
from pathlib import Path

from mtbctl.report.registry import ReportContext, load_sections

__all__ = ["run_section"]


def run_section(key: str, argv: list[str] | None = None) -> int:
    """Run report section ``key`` into ``--out`` (default experiments-out/ch4) and print
    the comparison with the thesis. Returns the number of checks whose verdict starts
    with "NOT" (documented deviations such as the a22 border are not counted)."""
    parser = argparse.ArgumentParser(description=f"Reproduce thesis {key} (chapter 4).")
    parser.add_argument("--out", type=Path, default=Path("experiments-out/ch4"))
    parser.add_argument("--resolution", type=float, default=1.0)
    args = parser.parse_args(argv)
    sections = {s.key: s for s in load_sections()}
    ctx = ReportContext(out=args.out, resolution=args.resolution)
    ctx.out.mkdir(parents=True, exist_ok=True)
    res = sections[key].run(ctx)
    print(f"== {res.title}")
    width = max(len(c.quantity) for c in res.comparisons)
    for c in res.comparisons:
        print(f"{c.quantity:<{width}}  model {c.model}  |  thesis {c.thesis} ({c.source})"
              f"  ->  {c.verdict}")
    for f in [*res.figures, *res.files]:
        print(f"wrote {f}")
    return sum(c.verdict.startswith("NOT") for c in res.comparisons)
