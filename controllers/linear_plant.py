"""The linearised plant a controller is designed on, with its metadata.

A :class:`LinearPlant` bundles the symbolic model, the parameter set, the steady state
(operating point), the named continuous ``control.StateSpace`` of the exact AD
linearisation (plant/linearize.py) and the metadata every export carries (model, preset,
overrides, passive design variant, speed and friction level).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import control
import numpy as np

from controllers.errors import DesignError
from plant.actuation import actuated_model, input_limits, nominal_input
from plant.actuator_bases import individual_base, loop_source_base
from plant.errors import ModelError
from plant.linearize import linearize
from plant.models import get_model
from plant.operating_point import OperatingPoint, find_steady_state
from plant.params import BrakeParams
from plant.presets import preset
from plant.symbolic import SymbolicModel
from plant.units import ms_to_kmh

__all__ = [
    "INPUT_ALIASES",
    "LinearPlant",
    "as_array",
    "build_plant",
    "linear_plant",
    "resolve_inputs",
]

INPUT_ALIASES: dict[str, tuple[str, ...]] = {
    "voltage": ("u_cmd",),
    "pressure": ("p_cmd",),
    "both": ("u_cmd", "p_cmd"),
}
"""Controlled-input sets by name (inputs of the actuated models of plant/actuators.py);
each also selects the suffixed inputs (``voltage``: ``u_cmd`` and every per-loop
``u_cmd_<loop>``; ``pressure``: ``p_cmd`` and every ``p_cmd_<m>``)."""


@dataclass
class LinearPlant:
    """A model linearised at a steady state, for controller design.

    Attributes
    ----------
    model : SymbolicModel
        The (actuated) model.
    params : BrakeParams
        Parameter set of the operating point.
    op : OperatingPoint
        Steady state (x, u, p and output values).
    sys : control.StateSpace
        Continuous linearisation in deviations from ``op``; states, inputs and outputs
        carry the model's names (all non-power outputs).
    meta : dict
        Plant metadata: ``model``, ``base_model``, ``actuation``, ``preset``,
        ``overrides``, ``design``.
    """

    model: SymbolicModel
    params: BrakeParams
    op: OperatingPoint
    sys: control.StateSpace
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the states."""
        return self.model.state_names

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs."""
        return self.model.input_names

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names of the outputs in :attr:`sys`."""
        return tuple(self.sys.output_labels)

    @property
    def y_op(self) -> np.ndarray:
        """Output values at the operating point (order of :attr:`output_names`)."""
        return np.array([self.op.outputs[n] for n in self.output_names])

    def units(self, names: Sequence[str]) -> list[str]:
        """SI units of the named signals."""
        return [self.model.units.get(n, "") for n in names]

    def signal_units(self) -> dict[str, str]:
        """SI unit of every state, input and output name."""
        names = (*self.state_names, *self.input_names, *self.output_names)
        return {n: self.model.units.get(n, "") for n in names}

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Input limits (SI)."""
        return input_limits(self.model)

    def operating_point_dict(self) -> dict[str, Any]:
        """Speed, friction and the steady state as plain data (for exports)."""
        return {
            "v_ms": self.params.v,
            "v_kmh": ms_to_kmh(self.params.v),
            "mu_level": self.params.mu_level,
            "friction_law": self.params.friction_law,
            "x": dict(zip(self.state_names, self.op.x.tolist(), strict=True)),
            "u": dict(zip(self.input_names, self.op.u.tolist(), strict=True)),
            "F_B": self.op.outputs.get("F_B"),
        }


def build_plant(
    model_name: str,
    params: BrakeParams,
    actuation: str = "both",
    design: str = "original",
) -> SymbolicModel:
    """Actuated model ``model_name`` + ``actuation`` (with sensor outputs).

    ``*-individual`` actuations need a model built with one cylinder-force input per
    magnet (single, double-*, four-magnet-lever*, and the flexible frame four-magnet with
    one per corner cylinder; :func:`plant.actuator_bases.individual_base`). ``*-per-loop``
    actuations (``voltage-per-loop``, ``both-individual-per-loop``; models with more
    than one electrical loop) have one DC converter per electrical loop
    (:func:`plant.actuator_bases.loop_source_base`).
    """
    if actuation.endswith("-per-loop"):
        base = loop_source_base(model_name, params, design,
                                cylinder_inputs="-individual" in actuation)
        return actuated_model(base, actuation)
    if actuation.endswith("-individual"):
        return actuated_model(individual_base(model_name, params, design), actuation)
    return actuated_model(get_model(model_name, params, design=design), actuation)


def _overrides(params: BrakeParams, preset_name: str | None) -> dict[str, Any]:
    if preset_name is None:
        return params.to_dict()
    ref = preset(preset_name).to_dict()
    return {k: v for k, v in params.to_dict().items() if ref.get(k) != v}


def linear_plant(
    model: SymbolicModel | str,
    params: BrakeParams,
    *,
    actuation: str = "both",
    design: str = "original",
    preset_name: str | None = None,
    meta: Mapping[str, Any] | None = None,
    x0: np.ndarray | None = None,
) -> LinearPlant:
    """Find the steady state at the nominal input and linearise there.

    Parameters
    ----------
    model : SymbolicModel or str
        An actuated model, or a registered model name (then ``actuation`` and
        ``design`` build it).
    params : BrakeParams
        Parameters of the operating point.
    actuation : {"voltage", "pressure", "both"}
        Actuators when ``model`` is a name.
    design : str
        Passive design variant when ``model`` is a name.
    preset_name : str, optional
        Preset the parameters came from (the overrides are stored relative to it).
    meta : mapping, optional
        Extra metadata.
    x0 : array, optional
        Start of the steady-state search (continuation from a nearby steady state, e.g.
        along the speed on the frame model, whose multi-contact steady states are not
        unique: at e_z = 0.8 mm and small mu the magnets can also rest on the inward
        endpieces, a statically unstable branch).
    """
    if isinstance(model, str):
        model = build_plant(model, params, actuation, design)
    actuators = model.info.actuators
    if actuators is None:
        raise ModelError(
            f"model {model.name!r} has no actuators; build it with plant.actuation."
            "actuated_model (inputs u_cmd / p_cmd)"
        )
    u0 = nominal_input(model, params)
    op = find_steady_state(model, params, u=u0, x0=x0)
    sys = linearize(model, op)
    info = {
        "model": model.name,
        "base_model": model.info.base_model or model.name,
        "actuation": actuators.kind,
        "preset": preset_name,
        "overrides": _overrides(params, preset_name),
        "design": design,
    }
    info.update(meta or {})
    return LinearPlant(model=model, params=params, op=op, sys=sys, meta=info)


def resolve_inputs(plant: LinearPlant, inputs: str | Sequence[str] | None) -> tuple[str, ...]:
    """Controlled inputs by alias (voltage, pressure, both) or names; checked."""
    if inputs is None:
        inputs = "voltage"
    if isinstance(inputs, str):
        prefixes = INPUT_ALIASES.get(inputs)
        if prefixes is None:
            inputs = (inputs,)
        else:
            alias = inputs
            inputs = tuple(n for n in plant.input_names
                           if any(n == p or n.startswith(p + "_") for p in prefixes))
            if not inputs:
                raise DesignError(
                    f"model {plant.model.name!r} has no {alias} inputs "
                    f"({', '.join(p + '*' for p in prefixes)}); its inputs are "
                    f"{', '.join(plant.input_names)}"
                )
    inputs = tuple(inputs)
    bad = [n for n in inputs if n not in plant.input_names]
    if bad or not inputs:
        raise DesignError(
            f"controlled input(s) {bad or list(inputs)} are not inputs of model "
            f"{plant.model.name!r}; expected names from {', '.join(plant.input_names)} "
            f"or one of {', '.join(INPUT_ALIASES)}"
        )
    return inputs


def as_array(values, shape: tuple[int, ...], what: str) -> np.ndarray:
    """``values`` as a float array of ``shape``, with a clear error otherwise."""
    arr = np.asarray(values, dtype=float)
    if arr.shape != shape:
        raise DesignError(f"{what} has shape {arr.shape}; expected {shape}")
    if not np.all(np.isfinite(arr)):
        raise DesignError(f"{what} has non-finite entries")
    return arr
