"""Policies shipped with the package (pickle-free exports, package data).

``controllers/rl/policies/<name>/policy.json`` + ``policy.npz`` (controllers/rl/export.py)
with ``controllers/rl/policies/index.json`` listing, best first, each policy's name,
model, actuator, env id, algorithm, seed, steps and the command that reproduces it.
"""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["POLICY_DIR", "shipped_index", "shipped_policies"]

POLICY_DIR = Path(__file__).with_name("policies")
"""Directory of the shipped policies."""


def shipped_index() -> list[dict]:
    """Entries of ``index.json`` (empty if none is shipped)."""
    f = POLICY_DIR / "index.json"
    if not f.is_file():
        return []
    return list(json.loads(f.read_text(encoding="utf-8"))["policies"])


def shipped_policies(model: str | None = None, actuator: str | None = None) -> list[Path]:
    """``policy.json`` paths of the shipped policies for ``model``/``actuator`` (best
    first, as listed in the index; files that are missing are skipped)."""
    out = []
    for e in shipped_index():
        if model is not None and e.get("model") != model:
            continue
        if actuator is not None and e.get("actuator") != actuator:
            continue
        p = POLICY_DIR / e["name"] / "policy.json"
        if p.is_file() and p.with_suffix(".npz").is_file():
            out.append(p)
    return out
