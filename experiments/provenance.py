"""Provenance of stored results: the commit a study's output was made at."""

from __future__ import annotations

import subprocess

__all__ = ["git_commit"]


def git_commit(default: str = "unknown commit") -> str:
    """Short hash of the checkout's HEAD, or ``default`` outside a git checkout."""
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return default
