"""Closed-loop linear study analysis: ``closed_loop_eig``.

For each study point the harness' actuated model (plant/actuators.py, as
:mod:`controllers.evaluation` builds it for that model) is linearised at the point's
steady state and closed with the point's controller, discretised with the controller's
zero-order hold; the eigenvalues are mapped to the s-plane (log z / T). ``passive``
points give the open-loop eigenvalues of the same actuated plant (actuator states
included), so a study can list ``passive`` beside the controllers and compare directly.

Where the controller is designed (option ``design_v_kmh``):

- ``0`` (default): at the point itself, one design per point ("what the best design of
  this kind achieves here");
- a speed > 0 in km/h: at the point's parameters with the speed replaced by that speed on
  the MEAN friction characteristic, i.e. the fixed-gain design a brake control unit
  would carry, evaluated off its design point (robustness over speed, mu level,
  e_z or any other grid axis). Designs are cached per design point, so a grid over the
  speed alone designs once.

Scheduled controllers (``scheduled-*``) always interpolate their own speed grid.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from typing import Any

import numpy as np

from controllers.baselines import design_none
from controllers.catalogue import CONTROLLERS as HARNESS_CONTROLLERS
from controllers.catalogue import actuation_for
from controllers.closed_loop import closed_loop_eigenvalues_s
from controllers.linear_plant import build_plant, linear_plant
from controllers.scheduling import params_at_speed
from mtbctl.study.registry import PointContext, register_analysis
from plant.errors import ModelError, unknown_choice
from plant.params import BrakeParams
from plant.units import kmh_to_ms

__all__ = ["closed_loop_point"]

_MAX_MODES = 12
"""Oscillatory closed-loop eigenvalues stored per point (largest real part first)."""


@lru_cache(maxsize=64)
def _designed(controller: str, model_name: str, design: str, params: BrakeParams,
              sample_time: float):
    model = build_plant(model_name, params, actuation_for(model_name), design)
    lp = linear_plant(model, params, design=design)
    if controller == "passive":
        return design_none(lp, sample_time)
    return HARNESS_CONTROLLERS[controller](lp, model, params, sample_time)


def closed_loop_point(controller: str, model_name: str, design: str, params: BrakeParams,
                      sample_time: float = 1e-3, design_v_kmh: float | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Closed-loop and open-loop eigenvalues (1/s) of ``controller`` at ``params``.

    Parameters
    ----------
    controller : str
        ``passive`` or a controller of :data:`controllers.catalogue.CONTROLLERS`.
    model_name, design : str
        Model and passive design variant.
    params : BrakeParams
        Parameters of the evaluation point.
    sample_time : float
        Controller sample time (s).
    design_v_kmh : float, optional
        Design speed (km/h, mean mu); None designs at ``params`` itself.

    Returns
    -------
    closed, open : numpy.ndarray
        Closed-loop eigenvalues (plant + controller states) and the eigenvalues of the
        actuated plant alone.
    """
    if controller != "passive" and controller not in HARNESS_CONTROLLERS:
        raise unknown_choice("controller", controller,
                             ["passive", *(n for n in HARNESS_CONTROLLERS if n != "none")])
    p_design = params
    if design_v_kmh is not None and controller != "passive":
        p_design = params_at_speed(params, kmh_to_ms(float(design_v_kmh)), "mean")
    ctrl = _designed(controller, model_name, design, p_design, float(sample_time))
    model = build_plant(model_name, params, actuation_for(model_name), design)
    lp = linear_plant(model, params, design=design)
    closed = closed_loop_eigenvalues_s(ctrl, lp, sample_time)
    return closed, np.linalg.eigvals(np.asarray(lp.sys.A))


def _closed_loop_eig(ctx: PointContext, options: Mapping[str, Any]) -> dict[str, Any]:
    dv = float(options["design_v_kmh"])
    if dv < 0.0:
        raise ModelError(f"options.closed_loop_eig.design_v_kmh = {dv:g}; expected 0 (design "
                         "at the point) or a design speed > 0 km/h")
    closed, open_ = closed_loop_point(ctx.controller, ctx.model_name, ctx.design, ctx.params,
                                      float(options["sample_time"]), dv or None)
    osc = closed[closed.imag > 1e-6]
    osc = osc[np.argsort(-osc.real)][:_MAX_MODES]
    return {
        "closed_loop.max_re": float(closed.real.max()),
        "closed_loop.max_re_osc": float(osc.real.max()) if osc.size else float("nan"),
        "closed_loop.stable": float(closed.real.max() < 0.0),
        "closed_loop.open_loop_max_re": float(open_.real.max()),
        "closed_loop.re": [float(z.real) for z in osc],
        "closed_loop.freq_hz": [float(z.imag / (2 * np.pi)) for z in osc],
    }


register_analysis(
    "closed_loop_eig", _closed_loop_eig,
    "closed-loop eigenvalues of the point's controller on the linearised actuated plant "
    "(zero-order hold): max Re, stability, open-loop max Re; design at the point "
    "(design_v_kmh = 0) or at design_v_kmh on mean mu (fixed gains off their design point)",
    options={"sample_time": 1e-3, "design_v_kmh": 0.0}, needs=("closed_loop",),
)
