"""Controller catalogue of the evaluation harness: names -> designs.

Controllers (:data:`CONTROLLERS`): ``none``, ``virtual-damper``, ``lqr-voltage``,
``lqr-pressure``, ``lqr-both``, ``lqr-voltage-ct`` (continuous design, evaluated with
the same 1 ms zero-order hold as the discrete ones), ``lqg-voltage``, ``lqg-pressure``
(both measuring coil current + brake force only), ``scheduled-voltage``,
``scheduled-both``, ``scheduled-pressure``, the washout variants ``*-hp``
(controllers/washout.py: only the vibration part of the measurements is fed back), the
partial washout ``lqr-pressure-pw`` (washout on the offset-carrying measurements only), the
envelope designs ``robust-pressure``, ``robust-both``, ``hinf-pressure``, ``hinf-both``
(with washout: ``robust-pressure-hp``, ``hinf-pressure-hp``) and ``mpc-pressure``
(controllers/envelope_designs.py, docs/envelope.md), and on the
four-magnet models passive + active ``design-dX+CONTROLLER``, and the passive
designs ``design-d1``, ``design-d2`` (uncontrolled,
parameters changed by plant/designs.py on the chapter-3 models) and ``design-d3``
(structural variants of the four-magnet models, where the default preset is
``thesis-ch5-lever4``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from controllers.baselines import design_none, design_virtual_damper
from controllers.envelope_designs import hinf_factory, mpc_factory, robust_factory
from controllers.linear_plant import LinearPlant, build_plant, linear_plant
from controllers.lqr import StateFeedback, design_lqr
from controllers.observer import design_lqg
from controllers.scenarios import FRAME_MODELS, Scenario, design_params, scenario_by_name
from controllers.scheduling import design_scheduled
from controllers.washout import Washout, offset_free_measurements
from plant.errors import ModelError, unknown_choice
from plant.model_info import is_frame
from plant.params import BrakeParams
from plant.presets import default_preset_name as plant_default_preset
from plant.presets import preset
from plant.symbolic import SymbolicModel

__all__ = [
    "CONTROLLERS",
    "INDIVIDUAL_MODELS",
    "LOOP_SOURCE_MODELS",
    "PASSIVE",
    "actuation_for",
    "default_params",
    "default_preset_name",
    "design_controller",
    "is_structural",
    "split_combination",
]

ControllerFactory = Callable[[LinearPlant, SymbolicModel, BrakeParams, float], Any]


def _sched(inputs):
    def make(lp, model, p_design, Ts):
        return design_scheduled(model, p_design, inputs=inputs, mu_level="mean",
                                sample_time=Ts, meta=lp.meta)
    return make


def _hp(factory: ControllerFactory) -> ControllerFactory:
    """The same design behind a washout on its measurements (controllers/washout.py)."""
    def make(lp, model, p, Ts):
        c = factory(lp, model, p, Ts)
        if hasattr(c, "measurement_op"):  # scheduled: the operating point at the design speed
            return Washout(c, c.measurement_op(np.append(lp.op.x, lp.params.v)))
        return Washout(c, [lp.op.outputs[n] for n in c.measurements])
    return make


CONTROLLERS: dict[str, ControllerFactory] = {
    "none": lambda lp, m, p, Ts: design_none(lp, Ts),
    "virtual-damper": lambda lp, m, p, Ts: design_virtual_damper(lp, sample_time=Ts),
    "lqr-voltage": lambda lp, m, p, Ts: design_lqr(lp, "voltage", sample_time=Ts),
    "lqr-pressure": lambda lp, m, p, Ts: design_lqr(lp, "pressure", sample_time=Ts),
    "lqr-both": lambda lp, m, p, Ts: design_lqr(lp, "both", sample_time=Ts),
    "lqr-voltage-ct": lambda lp, m, p, Ts: _as_sampled(design_lqr(lp, "voltage"), Ts),
    "lqg-voltage": lambda lp, m, p, Ts: design_lqg(lp, "voltage", sample_time=Ts),
    "lqg-pressure": lambda lp, m, p, Ts: design_lqg(lp, "pressure", sample_time=Ts),
    "scheduled-voltage": _sched("voltage"),
    "scheduled-both": _sched("both"),
    "scheduled-pressure": _sched("pressure"),
}
for _n in ("lqr-voltage", "lqr-pressure", "lqr-both", "lqg-pressure", "scheduled-pressure"):
    CONTROLLERS[f"{_n}-hp"] = _hp(CONTROLLERS[_n])


def _pw(factory: ControllerFactory) -> ControllerFactory:
    """The washout variant that filters only the measurements whose steady value moves
    with the operating point (controllers.washout.offset_free_measurements, found from
    the design point and a second steady state at 1.5x its speed, and +0.3 mm e_z on the
    frame); the others are fed back as they are."""
    def make(lp, model, p, Ts):
        c = factory(lp, model, p, Ts)
        meas = list(c.measurements)
        p2 = p.replace(v=1.5 * p.v, **({"e_z": p.e_z + 3e-4} if is_frame(model) else {}))
        lp2 = linear_plant(model, p2, x0=lp.op.x, meta=lp.meta)
        ys = [[q.op.outputs[n] for n in meas] for q in (lp, lp2)]
        w = Washout(c, ys[0], unfiltered=offset_free_measurements(meas, ys))
        w.name = f"{getattr(c, 'name', 'controller')}-pw"
        w.design_info["washout_unfiltered"] = list(w.unfiltered)
        return w
    return make


# washout on the offset-carrying measurements only (docs/control.md)
CONTROLLERS["lqr-pressure-pw"] = _pw(CONTROLLERS["lqr-pressure"])
# envelope designs (docs/envelope.md): multi-model robust feedback and constrained MPC
CONTROLLERS["robust-pressure"] = robust_factory("pressure")
CONTROLLERS["robust-both"] = robust_factory("both")
CONTROLLERS["hinf-pressure"] = hinf_factory("pressure")
CONTROLLERS["hinf-both"] = hinf_factory("both")
CONTROLLERS["mpc-pressure"] = mpc_factory


def _hp_of(name: str) -> ControllerFactory:
    """The washout variant of ``CONTROLLERS[name]``, looked up when it is designed (so a
    caller that caches the inner design, e.g. the frame table, caches both)."""
    def make(lp, model, p, Ts):
        return _hp(CONTROLLERS[name])(lp, model, p, Ts)
    return make


for _n in ("robust-pressure", "hinf-pressure"):
    CONTROLLERS[f"{_n}-hp"] = _hp_of(_n)
"""Controller names -> factory(plant at the design point, model, design params, Ts)."""

INDIVIDUAL_MODELS = ("single", "double-series", "double-parallel", "four-magnet-lever",
                     "four-magnet-lever-counterphase", "four-magnet")
"""Models evaluated with one cylinder per magnet (plant.actuator_bases.individual_base)."""

PASSIVE = ("design-d1", "design-d2", "design-d3")
"""Passive design variants evaluated uncontrolled (plant/designs.py): parameter factors
on the chapter-3 models, structural variants of the four-magnet models (d3 exists only
there)."""


def is_structural(model_name: str) -> bool:
    return model_name.startswith("four-magnet")


def _as_sampled(c: StateFeedback, Ts: float) -> StateFeedback:
    """A continuous design run with a zero-order hold (documented in the name)."""
    c.sample_time = Ts
    c.name = "lqr-voltage-ct"
    c.design_info["evaluated_with_zoh_s"] = Ts
    return c


LOOP_SOURCE_MODELS = ("double-parallel", "four-magnet-lever",
                      "four-magnet-lever-counterphase", "four-magnet")
"""Models with more than one electrical loop: one DC converter per loop is possible
(plant.actuator_bases.loop_source_base)."""


def actuation_for(model_name: str, loop_sources: bool = False) -> str:
    """Individual cylinders on the chapter-3 lever models, a common one elsewhere;
    ``loop_sources``: one DC converter per electrical loop (the models of
    :data:`LOOP_SOURCE_MODELS`: the lever and frame four-magnet models, double-parallel)."""
    if loop_sources:
        if model_name not in LOOP_SOURCE_MODELS:
            raise ModelError(f"loop_sources (one converter per loop) needs a model with "
                             f"more than one electrical loop ({', '.join(LOOP_SOURCE_MODELS)}"
                             f"), not {model_name!r}")
        return "both-individual-per-loop"
    return "both-individual" if model_name in INDIVIDUAL_MODELS else "both"


def design_controller(name: str, model_name: str, params: BrakeParams,
                      scenario: Scenario | str = "nominal", sample_time: float = 1e-3,
                      design: str = "original", loop_sources: bool = False):
    """Design controller ``name`` for ``scenario``'s design point.

    ``loop_sources``: on the plant with one DC converter per electrical loop
    (:data:`LOOP_SOURCE_MODELS`; inputs ``u_cmd_<loop>``, the alias ``voltage`` selects them all).

    Returns
    -------
    (controller, LinearPlant, SymbolicModel)
    """
    sc = scenario_by_name(scenario) if isinstance(scenario, str) else scenario
    if name not in CONTROLLERS:
        raise unknown_choice("controller", name, [*CONTROLLERS, *PASSIVE])
    p_d = design_params(params, sc)
    model = build_plant(model_name, p_d, actuation_for(model_name, loop_sources), design)
    lp = linear_plant(model, p_d, design=design,
                      meta={"design_point": sc.name, "model_name": model_name})
    ctrl = CONTROLLERS[name](lp, model, p_d, sample_time)
    return ctrl, lp, model


def default_preset_name(model_name: str) -> str:
    """Default preset of a model in the harness: thesis-ch5-frame (four-magnet),
    thesis-ch5-lever4 (four-magnet-lever*), thesis-ch4 (chapter-3 models)."""
    if model_name in FRAME_MODELS:
        return "thesis-ch5-frame"
    return plant_default_preset(model_name)


def default_params(model_name: str) -> BrakeParams:
    """Default base parameters of a model in the harness (:func:`default_preset_name`)."""
    return preset(default_preset_name(model_name))


def split_combination(controller: str) -> tuple[str | None, str | None]:
    """(passive design, active controller) of a name: ``design-d2`` -> (design-d2, None),
    ``lqr-both`` -> (None, lqr-both), ``design-d3+lqr-voltage`` -> both (the controller
    designed on, and run with, the passive variant; structural variants only)."""
    if controller in PASSIVE:
        return controller, None
    if controller in CONTROLLERS:
        return None, controller
    head, plus, tail = controller.partition("+")
    if plus and head in PASSIVE and tail in CONTROLLERS:
        return head, tail
    raise unknown_choice("controller", controller, [*CONTROLLERS, *PASSIVE],
                         extra=" or DESIGN+CONTROLLER (e.g. design-d3+lqr-voltage on the "
                         "four-magnet models)")
