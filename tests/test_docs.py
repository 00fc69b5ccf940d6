"""The repository stands alone: its docs and reports cite only what is in it."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tracked(suffixes=(".py", ".md", ".toml")) -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):  # pragma: no cover - sdist
        pytest.skip("not a git checkout")
    return [ROOT / f for f in out if f.endswith(suffixes) and (ROOT / f).is_file()]


def test_model_notes_equal_the_shipped_interpretation_notes():
    docs = (ROOT / "docs" / "model_notes.md").read_text("utf-8")
    shipped = (ROOT / "mtbctl" / "report" / "interpretation.md").read_text("utf-8")
    assert docs.endswith(shipped)


def test_no_reference_to_files_outside_the_repository():
    """No DESIGN.md, no top-level NOTES.md (only plant/frame/NOTES.md exists)."""
    bad = []
    for f in _tracked():
        if f == Path(__file__).resolve():
            continue
        for n, line in enumerate(f.read_text("utf-8").splitlines(), 1):
            if "DESIGN.md" in line or re.search(r"(?<![/\w])NOTES\.md", line):
                bad.append(f"{f.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not bad, "\n".join(bad)


def test_no_internal_issue_labels():
    bad = []
    for f in _tracked():
        if f == Path(__file__).resolve():
            continue
        for n, line in enumerate(f.read_text("utf-8").splitlines(), 1):
            if re.search(r"\b[Ii]ssue[- ]\d+\b", line):
                bad.append(f"{f.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not bad, "\n".join(bad)


def test_cited_repository_paths_exist():
    """Every ``docs/*.md`` / ``plant/.../NOTES.md`` path that a doc or report cites exists."""
    missing = set()
    for f in _tracked():
        for m in re.finditer(r"\b((?:docs|plant/frame)/[\w./-]+\.md)\b", f.read_text("utf-8")):
            if not (ROOT / m.group(1)).is_file():
                missing.add(f"{f.relative_to(ROOT)} cites {m.group(1)}")
    assert not missing, "\n".join(sorted(missing))
