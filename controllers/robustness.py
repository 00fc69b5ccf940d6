"""Robustness sweeps of a fixed design: closed-loop max Re(lambda) off its design point
(mu level, speed, pick-up welding e_z)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from controllers.closed_loop import closed_loop_max_re
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel

__all__ = ["E_Z_GRID_MM", "robustness", "robustness_ez"]


def robustness(ctrl, model: SymbolicModel, params: BrakeParams,
               levels: Sequence[str] = ("high", "mean", "low"),
               v_kmh: Sequence[float] = (5, 10, 15, 20, 25, 30, 40, 50, 60, 70),
               sample_time: float = 1e-3) -> dict[str, Any]:
    """Closed-loop max Re(lambda) of ``ctrl`` off its design point, per mu level and
    speed, and where it stops stabilising (``unstable_v_kmh`` per level)."""
    return {lvl: closed_loop_max_re(ctrl, model, params, v_kmh, lvl, sample_time)
            for lvl in levels}


E_Z_GRID_MM: tuple[float, ...] = (0.0, 0.2, 0.4, 0.45, 0.47, 0.5, 0.6, 0.8, 1.0)
"""Pick-up welding heights (mm) of :func:`robustness_ez`."""


def robustness_ez(ctrl, model: SymbolicModel, params: BrakeParams,
                  e_z_mm: Sequence[float] = E_Z_GRID_MM,
                  levels: Sequence[str] = ("high", "mean", "low"),
                  v_kmh: Sequence[float] = (5, 10, 15, 20, 25, 30, 40, 50, 60, 70),
                  sample_time: float = 1e-3, progress: bool = False) -> dict[str, Any]:
    """Closed-loop max Re(lambda) of a fixed design over e_z, speed and mu level.

    The frame plant is linearised at every (level, e_z, speed) (steady state by
    :func:`plant.frame.steady.frame_steady_state`) and closed with ``ctrl`` as in
    :func:`closed_loop_max_re`.

    Returns
    -------
    dict
        Per level: ``e_z_mm``, ``max_re`` (max over the speeds per e_z), ``per_speed``
        (list of closed_loop_max_re results), ``unstable`` (list of [e_z_mm, v_kmh]
        where max Re > 0), ``stable_e_z_mm`` (e_z values stable at every speed).
    """
    from tqdm import tqdm

    out: dict[str, Any] = {}
    pairs = [(lvl, ez) for lvl in levels for ez in e_z_mm]
    for lvl, ez in tqdm(pairs, desc="robustness over e_z", disable=not progress):
        r = closed_loop_max_re(ctrl, model, params.replace(e_z=float(ez) * 1e-3), v_kmh,
                               lvl, sample_time)
        d = out.setdefault(lvl, {"e_z_mm": [], "max_re": [], "per_speed": [],
                                 "unstable": [], "stable_e_z_mm": []})
        d["e_z_mm"].append(float(ez))
        d["max_re"].append(r["max_re_overall"])
        d["per_speed"].append(r)
        d["unstable"] += [[float(ez), v] for v in r["unstable_v_kmh"]]
        if not r["unstable_v_kmh"]:
            d["stable_e_z_mm"].append(float(ez))
    return out
