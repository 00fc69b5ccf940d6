"""The repository stands alone: no file outside the tests names a path of the machine it
was made on (shipped policies' summaries, result tables, docs)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MACHINE = re.compile(r"(?<![\w.])/(tmp|root|home|work|Users)/")


def _tracked() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                             check=True, timeout=30).stdout
    except (OSError, subprocess.SubprocessError):
        pytest.skip("not a git checkout")
    return [ROOT / f for f in out.splitlines()
            if not f.startswith("tests/") and f.endswith((".json", ".md", ".py", ".toml"))]


def test_no_absolute_machine_paths():
    hits = []
    for f in _tracked():
        if not f.is_file() or f.stat().st_size > 5_000_000:
            continue
        for k, line in enumerate(f.read_text("utf-8", errors="replace").splitlines(), 1):
            if MACHINE.search(line):
                hits.append(f"{f.relative_to(ROOT)}:{k}: {line.strip()[:80]}")
    assert not hits, "paths of a machine in the repository:\n" + "\n".join(hits[:20])
