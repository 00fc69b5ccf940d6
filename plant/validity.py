"""Range of validity of the plant models, checked on computed states.

The lever mechanics of every model (thesis 3.1-3.3) is linear in the rotation angles:
it is a small-angle model. Its results mean nothing once a magnet turns by a sizeable
fraction of a radian (with ``u_src = 1e6 V`` the single model's steady state has
alpha = 5 rad). :func:`validity_problems` lists every angle state beyond
:data:`ALPHA_MAX` and every non-finite value; the command line then flags the result
``valid: false`` in JSON and prints a warning on stderr (docs/cli.md, "Validity").
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["ALPHA_MAX", "validity_problems", "validity_record"]

ALPHA_MAX = 0.1
"""Largest magnet rotation |alpha| (rad) inside the small-angle model (about 14 times the
nominal steady-state angle of Table 4.1)."""


def validity_problems(state_names: Sequence[str], x: ArrayLike) -> list[str]:
    """Reasons why the state(s) ``x`` (one row per sample) are outside the model's range.

    Parameters
    ----------
    state_names : sequence of str
        Names of the columns of ``x``.
    x : array
        A state vector or a history (samples x states), SI units.
    """
    X = np.atleast_2d(np.asarray(x, dtype=float))
    out = []
    if not np.isfinite(X).all():
        bad = [n for n, ok in zip(state_names, np.isfinite(X).all(axis=0)) if not ok]
        out.append(f"non-finite state(s) {', '.join(bad)}")
    for j, name in enumerate(state_names):
        if name.startswith("alpha"):
            peak = float(np.nanmax(np.abs(X[:, j]))) if X.size else 0.0
            if peak > ALPHA_MAX:
                out.append(f"|{name}| = {peak:.3g} rad exceeds the small-angle range "
                           f"{ALPHA_MAX:g} rad of the lever model")
    return out


def validity_record(state_names: Sequence[str], x: ArrayLike) -> dict:
    """``{"valid": bool, "validity_problems": [...]}`` for JSON outputs."""
    problems = validity_problems(state_names, x)
    return {"valid": not problems, "validity_problems": problems}
