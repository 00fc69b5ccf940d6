"""Composition of the actuators (plant/actuators.py) onto a plant model.

The voltage supply and the cylinder are composed onto any base
:class:`~plant.symbolic.SymbolicModel` that has the input ``u_src`` and the parameter
``F_cyl`` (the single, double and N-magnet lever models), WITHOUT editing the base
equations (README: one symbolic model per system): the base right-hand side and outputs
are taken as they are
and ``casadi.substitute`` replaces

- the input ``u_src`` by the converter output state ``u_conv``, and
- the parameter ``F_cyl`` by the cylinder force (2.1) of the pressure state ``p_cyl``.

New states come after the base states, new inputs replace ``u_src``:

================  =======  ===================================================
name              unit     meaning
================  =======  ===================================================
``u_pade``        V        state of the first-order Padé delay (only if T_delay > 0)
``u_conv``        V        converter output voltage (state), drives the coils
``p_cyl``         Pa       cylinder chamber pressure (state), common to all cylinders
``u_cmd``         V        voltage command (input)
``*_<loop>``      V        per-loop converter (``*-per-loop``): ``u_pade_<loop>``,
                           ``u_conv_<loop>``, ``u_cmd_<loop>`` per base input ``u_src_<loop>``
``p_cmd``         Pa       pressure command (input)
================  =======  ===================================================

The submodels (DC converter lag with optional Padé delay, valve + chamber of the
pneumatic cylinder and its force (2.1)) are described in :mod:`plant.actuators`.

**Limits.** The limits are hard clips *in the model* (casadi ``fmin``/``fmax``), so any
controller, including an RL policy, sees the same saturated actuator; the controllers
themselves do not clip, and the time the *command* spends outside the limits is the
``saturated_s`` metric. The linearisation is taken at a nominal input strictly inside
the limits, where the clips have slope 1: it sees the unsaturated actuator (lag, Padé
delay, valve time constant) and nothing of the limits. The states stay inside the limits
by construction (a first-order lag of a clipped signal). A sampled controller adds its
own delay through the zero-order hold (about half a sample); a computation delay of the
brake control unit is best represented by ``T_delay`` (the Padé state is then part of
the linear design model).

**Nominal input.** :func:`nominal_input` chooses the pressure command whose cylinder
force equals the parameter set's ``F_cyl`` (0 N in Table 4.1, 3000 N in Table 5.1), so
an actuated model at its nominal input has exactly the steady state of its base model.
With the default cylinder, F_cyl = 3000 N needs 6.8 bar, the pressure measured in the
field tests (thesis Fig. 2.4(b)).
"""

from __future__ import annotations

import math
from functools import lru_cache

import casadi as ca
import numpy as np

from plant.actuators import PneumaticCylinder, VoltageSupply
from plant.errors import ModelError, ParameterError, unknown_choice
from plant.model_info import ActuatorSet
from plant.operating_point import OperatingPoint
from plant.params import BrakeParams
from plant.sensors import add_sensor_outputs
from plant.symbolic import PARAM_NAMES, SymbolicModel, pack_params

__all__ = [
    "ACTUATIONS",
    "actuate",
    "actuated_model",
    "input_limits",
    "nominal_input",
]


ACTUATIONS: dict[str, tuple[bool, bool]] = {
    "voltage": (True, False),
    "pressure": (False, True),
    "both": (True, True),
    "pressure-individual": (False, True),
    "both-individual": (True, True),
    "voltage-per-loop": (True, False),
    "both-individual-per-loop": (True, True),
}
"""Named actuator sets: (voltage supply, pneumatic cylinder). ``pressure`` alone keeps
the ideal source voltage ``u_src`` as an input. ``*-individual``: one valve + cylinder
per magnet (the base model must be built with ``LeverOptions(cylinder_inputs=True)``,
see :func:`plant.actuator_bases.individual_base`), so that pressure differences between
the magnets can act on asymmetric modes, which a common voltage or pressure cannot
reach. ``*-per-loop`` (models with more than one electrical loop: ``double-parallel``, the
four-magnet lever models and the flexible frame): one DC converter per electrical loop
(base from :func:`plant.actuator_bases.loop_source_base`): inputs ``u_cmd_<loop>``, states
``u_conv_<loop>`` (``u_pade_<loop>``), so that a voltage difference between the loops
can act on asymmetric modes (Design 3: left/right)."""


def _param_index(base: SymbolicModel, name: str) -> int:
    try:
        return list(PARAM_NAMES).index(name)
    except ValueError:
        raise ModelError(
            f"model {base.name!r} has no parameter {name!r}; actuators need u_src and F_cyl"
        ) from None


def actuate(
    base: SymbolicModel,
    supply: VoltageSupply | None = VoltageSupply(),
    cylinder: PneumaticCylinder | None = None,
    name: str | None = None,
) -> SymbolicModel:
    """Compose actuators onto ``base`` (cached per base model and actuator set).

    Parameters
    ----------
    base : SymbolicModel
        Model with input ``u_src`` and parameter ``F_cyl``.
    supply : VoltageSupply or None
        DC converter; None keeps ``u_src`` as an ideal input.
    cylinder : PneumaticCylinder or None
        Pneumatic cylinder; None keeps ``F_cyl`` a parameter.
    name : str, optional
        Name of the new model (default ``<base>+voltage``, ``+pressure`` or ``+both``).

    Returns
    -------
    SymbolicModel
        States: base states, then ``u_pade`` (if a delay), ``u_conv``, ``p_cyl``; inputs
        ``u_cmd`` (or ``u_src``) and ``p_cmd``; outputs: base outputs plus ``u_conv``,
        ``p_cyl``, ``F_cyl``. ``info.actuators`` holds the actuator objects.
    """
    if supply is None and cylinder is None:
        raise ModelError("actuate() needs a voltage supply, a cylinder or both")
    return _actuate(base, supply, cylinder, name)


@lru_cache(maxsize=64)
def _actuate(base, supply, cylinder, name):
    if not any(n == "u_src" or n.startswith("u_src_") for n in base.input_names):
        raise ModelError(f"model {base.name!r} has no input 'u_src' (or 'u_src_<loop>'); "
                         "cannot add actuators")
    i_F = _param_index(base, "F_cyl")

    new_states: list[ca.SX] = []
    new_rhs: list[ca.SX] = []
    state_names: list[str] = []
    units = dict(base.units)
    guess_extra: list[ca.SX] = []

    inputs = [base.u[k] for k in range(base.n_inputs)]
    input_names = list(base.input_names)
    outputs_extra: dict[str, ca.SX] = {}

    # voltage inputs: u_src, or one u_src_<loop> per loop (frame loop_sources); each
    # gets its own converter (u_conv[_<loop>], command u_cmd[_<loop>])
    volt_idx = [k for k, n in enumerate(base.input_names)
                if n == "u_src" or n.startswith("u_src_")]
    u_src_value: dict[int, ca.SX] = {}
    u_src_guess: dict[int, ca.SX] = {}
    for k in volt_idx:
        if supply is None:
            u_src_value[k] = base.u[k]
            u_src_guess[k] = base.u[k]
            continue
        sfx = base.input_names[k][len("u_src"):]
        u_cmd = ca.SX.sym(f"u_cmd{sfx}")
        u_in = ca.fmin(ca.fmax(u_cmd, 0.0), supply.u_max)
        if supply.T_delay > 0.0:
            z = ca.SX.sym(f"u_pade{sfx}")
            new_states.append(z)
            new_rhs.append((u_in - z) / (0.5 * supply.T_delay))
            state_names.append(f"u_pade{sfx}")
            units[f"u_pade{sfx}"] = "V"
            guess_extra.append(u_in)
            u_del = 2.0 * z - u_in
        else:
            u_del = u_in
        u_conv = ca.SX.sym(f"u_conv{sfx}")
        new_states.append(u_conv)
        new_rhs.append((u_del - u_conv) / supply.T_conv)
        state_names.append(f"u_conv{sfx}")
        units[f"u_conv{sfx}"] = "V"
        guess_extra.append(u_in)
        inputs[k] = u_cmd
        input_names[k] = f"u_cmd{sfx}"
        units[f"u_cmd{sfx}"] = "V"
        u_src_value[k] = u_conv
        u_src_guess[k] = u_in
        outputs_extra[f"u_conv{sfx}"] = u_conv

    p_sub = [base.p[k] for k in range(base.p.numel())]
    p_guess = list(p_sub)
    u_base_sub = [base.u[k] for k in range(base.n_inputs)]
    u_base_guess = list(u_base_sub)
    per_magnet = [k for k, n in enumerate(base.input_names) if n.startswith("F_cyl")]
    if cylinder is not None and per_magnet:
        # Individually controlled cylinders: one valve + chamber per magnet; the common
        # parameter F_cyl is replaced by 0, each magnet's input F_cyl_<m> by its force.
        p_sub[i_F] = ca.SX(0)
        p_guess[i_F] = ca.SX(0)
        for k in per_magnet:
            sfx = base.input_names[k][len("F_cyl"):].replace("_in", "")
            p_cmd = ca.SX.sym(f"p_cmd{sfx}")
            p_in = ca.fmin(ca.fmax(p_cmd, 0.0), cylinder.p_max)
            p_cyl = ca.SX.sym(f"p_cyl{sfx}")
            new_states.append(p_cyl)
            rate = (p_in - p_cyl) / cylinder.T_p
            new_rhs.append(ca.fmin(ca.fmax(rate, -cylinder.dp_max), cylinder.dp_max))
            state_names.append(f"p_cyl{sfx}")
            units[f"p_cyl{sfx}"] = "Pa"
            units[f"p_cmd{sfx}"] = "Pa"
            guess_extra.append(p_in)
            inputs[k] = p_cmd
            input_names[k] = f"p_cmd{sfx}"
            u_base_sub[k] = cylinder.force(p_cyl)
            u_base_guess[k] = cylinder.force(p_in)
            outputs_extra[f"p_cyl{sfx}"] = p_cyl
            outputs_extra[f"F_cyl{sfx}"] = cylinder.force(p_cyl)
            units[f"F_cyl{sfx}"] = "N"
    elif cylinder is not None:
        p_cmd = ca.SX.sym("p_cmd")
        p_in = ca.fmin(ca.fmax(p_cmd, 0.0), cylinder.p_max)
        p_cyl = ca.SX.sym("p_cyl")
        new_states.append(p_cyl)
        rate = (p_in - p_cyl) / cylinder.T_p
        new_rhs.append(ca.fmin(ca.fmax(rate, -cylinder.dp_max), cylinder.dp_max))
        state_names.append("p_cyl")
        units["p_cyl"] = "Pa"
        guess_extra.append(p_in)
        inputs.append(p_cmd)
        input_names.append("p_cmd")
        units["p_cmd"] = "Pa"
        p_sub[i_F] = cylinder.force(p_cyl)
        p_guess[i_F] = cylinder.force(p_in)
        outputs_extra["p_cyl"] = p_cyl
        outputs_extra["F_cyl"] = cylinder.force(p_cyl)
        units["F_cyl"] = "N"
    elif per_magnet:
        raise ModelError(f"model {base.name!r} has per-magnet cylinder inputs; give a cylinder")

    for k in volt_idx:
        u_base_sub[k] = u_src_value[k]
        u_base_guess[k] = u_src_guess[k]

    old = ca.vertcat(base.u, base.p)
    new = ca.vertcat(*u_base_sub, *p_sub)
    xdot_base = ca.substitute(base.xdot, old, new)
    outs = list(base.outputs.values())
    outs_sub = ca.substitute([ca.SX(o) for o in outs], [old], [new])
    outputs = dict(zip(base.outputs, outs_sub, strict=True))
    for k, v in outputs_extra.items():
        outputs[k] = v
    guess_base = ca.substitute(base.guess, old, ca.vertcat(*u_base_guess, *p_guess))

    kind = {(True, False): "voltage", (False, True): "pressure", (True, True): "both"}[
        (supply is not None, cylinder is not None)
    ] + ("-individual" if per_magnet else "") + (
        "-per-loop" if any(n.startswith("u_src_") for n in base.input_names) else "")
    info = base.info.with_(
        actuators=ActuatorSet(supply, cylinder, kind),
        base_model=base.name,
        base_inputs=base.input_names,
    )
    if base.info.steady_state is not None:
        # The base has its own steady-state solver (four-magnet frame): solve the base at
        # the inputs the actuators deliver in steady state and append the actuator states
        # (which then sit at their clipped commands).
        new_u = ca.vertcat(*inputs)
        info = info.with_(steady_state=_BaseSteadyState(
            base, i_F,
            ca.Function("to_base", [new_u, base.p],
                        [ca.vertcat(*u_base_guess), ca.vertcat(*p_guess),
                         ca.vertcat(*guess_extra)]),
        ))
    return SymbolicModel(
        name=name or f"{base.name}+{kind}",
        x=ca.vertcat(base.x, *new_states),
        u=ca.vertcat(*inputs),
        p=base.p,
        xdot=ca.vertcat(xdot_base, *new_rhs),
        outputs=outputs,
        state_names=(*base.state_names, *state_names),
        input_names=tuple(input_names),
        units=units,
        guess=ca.vertcat(guess_base, *guess_extra),
        magnet_states=base.magnet_states,
        magnet_names=base.magnet_names,
        info=info,
    )


class _BaseSteadyState:
    """Steady-state hook of an actuated model whose base has its own solver.

    ``to_base(u, p) -> (u_base, p_base, x_act)`` maps the actuated inputs to the base
    inputs (converter output = clipped voltage command, cylinder forces (2.1) of the
    clipped pressure commands), the packed parameters (``F_cyl`` replaced by the common
    cylinder force, or 0 with individual cylinders) and the actuator states at rest.
    """

    def __init__(self, base: SymbolicModel, i_F: int, to_base: ca.Function) -> None:
        self.base = base
        self.i_F = i_F
        self.to_base = to_base

    def __call__(self, model: SymbolicModel, params: BrakeParams, u=None, x0=None):
        if u is None:
            u = nominal_input(model, params)
        u_vec = np.atleast_1d(np.asarray(u, dtype=float)).ravel()
        if u_vec.size != model.n_inputs:
            raise ModelError(f"model {model.name!r} has {model.n_inputs} inputs "
                             f"({', '.join(model.input_names)}); got {u_vec.size} values")
        p = pack_params(params)
        u_b, p_b, x_act = (np.asarray(a, dtype=float).ravel()
                           for a in self.to_base(u_vec, p))
        params_b = params
        if p_b[self.i_F] != p[self.i_F]:
            params_b = params.replace(F_cyl=float(p_b[self.i_F]))
        nb = self.base.n_states
        x0_b = None if x0 is None else np.asarray(x0, dtype=float)[:nb]
        hook = self.base.info.steady_state
        assert hook is not None  # checked when the actuated model was built
        op_b = hook(self.base, params_b, u=u_b, x0=x0_b)
        x = np.concatenate([op_b.x, x_act])
        fx = np.asarray(model.f(x, u_vec, p)).ravel()
        return OperatingPoint(
            model_name=model.name, x=x, u=u_vec, p=p, params=params,
            state_names=model.state_names, outputs=model.output_values(x, u_vec, p),
            residual=float(np.abs(fx).max()), iterations=op_b.iterations,
        )


def actuated_model(
    base: SymbolicModel,
    actuation: str = "both",
    supply: VoltageSupply | None = None,
    cylinder: PneumaticCylinder | None = None,
    sensors: bool = True,
) -> SymbolicModel:
    """Compose the named actuator set (:data:`ACTUATIONS`) onto ``base``.

    ``supply`` and ``cylinder`` override the default actuator parameters; ``sensors``
    adds the sensor outputs of :func:`plant.sensors.add_sensor_outputs`.
    """
    try:
        with_supply, with_cyl = ACTUATIONS[actuation]
    except KeyError:
        raise unknown_choice("actuation", actuation, ACTUATIONS) from None
    has_inputs = any(n.startswith("F_cyl") for n in base.input_names)
    if ("-individual" in actuation) != has_inputs:
        raise ModelError(
            f"actuation {actuation!r} needs a base model "
            + ("with" if not has_inputs else "without")
            + " per-magnet cylinder inputs (plant.actuator_bases.individual_base)"
        )
    has_loops = any(n.startswith("u_src_") for n in base.input_names)
    if actuation.endswith("-per-loop") != has_loops:
        raise ModelError(
            f"actuation {actuation!r} needs a base model "
            + ("with" if not has_loops else "without")
            + " one source voltage per loop (plant.actuator_bases.loop_source_base)"
        )
    model = actuate(
        base,
        (supply or VoltageSupply()) if with_supply else None,
        (cylinder or PneumaticCylinder()) if with_cyl else None,
    )
    return add_sensor_outputs(model) if sensors else model


def _actuators(model: SymbolicModel) -> tuple[VoltageSupply | None, PneumaticCylinder | None]:
    act = model.info.actuators
    return (act.supply, act.cylinder) if act is not None else (None, None)


def _supply(model: SymbolicModel, name: str) -> VoltageSupply:
    supply = _actuators(model)[0]
    if supply is None:
        raise ModelError(f"input {name!r} of {model.name!r} needs a voltage supply; the "
                         "model has none")
    return supply


def _cylinder(model: SymbolicModel, name: str) -> PneumaticCylinder:
    cylinder = _actuators(model)[1]
    if cylinder is None:
        raise ModelError(f"input {name!r} of {model.name!r} needs an actuation cylinder; "
                         "the model has none")
    return cylinder


def nominal_input(model: SymbolicModel, params: BrakeParams) -> np.ndarray:
    """Nominal input vector of ``model`` for ``params`` (SI units).

    Voltage inputs (``u_src``, ``u_cmd`` and the per-loop ``u_src_<loop>``,
    ``u_cmd_<loop>``) take ``params.u_src``; the pressure command
    takes the pressure whose cylinder force equals ``params.F_cyl``.

    Raises
    ------
    ParameterError
        If the nominal voltage is not strictly inside (0, u_max) (the controller could
        not act both ways) or the pressure is outside (0, p_max).
    """
    u = []
    for name in model.input_names:
        if name == "u_src" or name.startswith("u_src_"):
            u.append(params.u_src)
        elif name == "u_cmd" or name.startswith("u_cmd_"):
            supply = _supply(model, name)
            if not 0.0 < params.u_src < supply.u_max:
                raise ParameterError(
                    f"nominal voltage u_src = {params.u_src:g} V must lie inside "
                    f"(0, u_max = {supply.u_max:g} V) so the controller can act both ways"
                )
            u.append(params.u_src)
        elif name.startswith("p_cmd"):
            u.append(_cylinder(model, name).pressure_for_force(params.F_cyl))
        else:
            raise ModelError(f"no nominal value known for input {name!r} of {model.name!r}")
    return np.asarray(u, dtype=float)


def input_limits(model: SymbolicModel) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits (SI) of each input of ``model`` (inf where unlimited)."""
    lo, hi = [], []
    for name in model.input_names:
        if name == "u_cmd" or name.startswith("u_cmd_"):
            lo.append(0.0)
            hi.append(_supply(model, name).u_max)
        elif name.startswith("p_cmd"):
            lo.append(0.0)
            hi.append(_cylinder(model, name).p_max)
        elif name == "u_src" or name.startswith("u_src_"):
            lo.append(0.0)
            hi.append(math.inf)
        else:
            lo.append(-math.inf)
            hi.append(math.inf)
    return np.asarray(lo), np.asarray(hi)
