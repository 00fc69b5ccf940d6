"""Active alternatives to a passive change, judged over the envelope (lever model).

For each controller named in the envelope's ``[active]`` table: design it on the original
four-magnet lever with one valve + cylinder per magnet (the harness' actuation,
controllers/evaluation.py) at the harness' design point (20 km/h, mean mu), with the
envelope's valve limits, and report the closed-loop max Re lambda at every lever grid
point (speed x mu level) and the actuator effort: the largest RMS pressure command
(bar, norm over the four corners) of the linear closed loop over 2 s from the same
asym2 deflection (1 mrad per magnet, pattern (+,+,-,-)) at every grid point. The
linear analysis sees the valve and converter dynamics, not their limits (the limits act
in the nonlinear runs of ``mtbctl evaluate``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from mtbctl.common import resolve_params
from mtbctl.envelope.spec import EnvelopeSpec

__all__ = ["active_alternatives", "asym2_deflection"]


def asym2_deflection(model, amplitude: float = 1e-3) -> np.ndarray:
    """State deviation with the lever angles in the asym2 pattern (rad per magnet)."""
    from plant.lever4 import PATTERNS

    x = np.zeros(model.n_states)
    for sign, m in zip(PATTERNS["asym2"], ("A", "B", "C", "D"), strict=True):
        x[model.state_names.index(f"alpha_{m}")] = sign * amplitude
    return x


def active_alternatives(spec: EnvelopeSpec, progress: Callable[[str, float], None] | None = None,
                        sample_time: float = 1e-3) -> list[dict[str, Any]]:
    """Closed-loop max Re and effort of each active alternative over the lever envelope.

    Returns
    -------
    list of dict
        Per controller: ``controller``, ``max_re`` (1/s), ``unstable_points``,
        ``n_points``, ``effort`` (bar), ``effort_unit``, ``max_re_points``.
    """
    from controllers.catalogue import design_controller
    from controllers.robust import (
        design_multimodel,
        envelope_abscissa,
        envelope_plants,
        linear_effort,
    )

    sets = [f"{k}={v}" for k, v in spec.params.items()]
    p = resolve_params(spec.preset, sets, None)
    out = []
    names = spec.active["controllers"]
    grid = None
    nominal = None
    for k, name in enumerate(names):
        if progress:
            progress(f"active: {name}", k / max(len(names), 1))
        base = ("lqr-pressure" if name in ("robust-pressure", "hinf-pressure", "mpc-pressure")
                else name)
        ctrl, lp, model = design_controller(base, "four-magnet-lever", p, "brake-mean",
                                            sample_time)
        if grid is None:
            grid = envelope_plants(model, p, spec.speeds_kmh, spec.mu_levels,
                                   sample_time=sample_time)
        if name == "lqr-pressure":
            nominal = ctrl
        if name == "robust-pressure":
            ctrl = design_multimodel(nominal or ctrl, grid, margin=spec.margin)
        if name == "hinf-pressure":
            from controllers.hinf import design_hinf

            ctrl = design_hinf(nominal or ctrl, lp, grid, margin=spec.margin)
        if name == "mpc-pressure":
            from controllers.mpc import design_mpc
            from plant.actuators import PneumaticCylinder
            from plant.units import BAR

            act = model.info.actuators
            cyl = (act.cylinder if act is not None else None) or PneumaticCylinder()
            ctrl = design_mpc(lp, sample_time=sample_time,
                              p_max=spec.active["p_max_bar"] * BAR,
                              rate_band=cyl.T_p * spec.active["dp_max_bar_s"] * BAR)
        if not hasattr(ctrl, "gains_at"):  # one gain (a scheduled design has one per speed)
            K = np.asarray(ctrl.K)
            re = envelope_abscissa(K, grid, ctrl.controlled, sample_time)
            eff = linear_effort(K, grid, ctrl.controlled, sample_time,
                                asym2_deflection(model))["max"]
        else:  # scheduled: gains per speed
            re_pts, effs = [], []
            for g in grid:
                Kg, _, _ = ctrl.gains_at(g.plant.params.v)
                re_pts.append(envelope_abscissa(Kg, [g], ctrl.controlled, sample_time)[0])
                effs.append(linear_effort(Kg, [g], ctrl.controlled, sample_time,
                                          asym2_deflection(model))["max"])
            re, eff = np.array(re_pts), float(max(effs))
        out.append({"controller": name, "max_re": float(np.max(re)),
                    "unstable_points": int(np.sum(re > 0)), "n_points": len(grid),
                    "meets_margin": bool(np.max(re) <= -spec.margin),
                    "effort": float(eff), "effort_unit": "bar",
                    "max_re_points": [float(r) for r in re]})
    return out
