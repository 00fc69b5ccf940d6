"""Envelope specifications (TOML): operating envelope, design space, objective, constraints.

An envelope file describes the question "which passive change (or which controller) keeps
the brake free of self-excited vibration over the whole envelope at the highest mean
brake force?" (docs/envelope.md). Example::

    [envelope]
    name = "original_frame"
    preset = "thesis-ch5-lever4"        # lever model (optimisation)
    frame_preset = "thesis-ch5-frame"   # flexible frame (verification)
    speed_kmh = { range = [3.0, 100.0], n = 12 }
    mu_levels = ["low", "mean", "high"]
    e_z_mm = { range = [0.0, 1.0], n = 5 }   # frame verification only

    [params]                    # overrides of the lever preset
    v_eps = 0.0

    [design]
    wiring = ["original", "d3", "parallel4"]   # discrete choices

    [design.stiffness_factor]   # continuous: bounds and start
    bounds = [0.8, 1.5]
    start = 1.0

    [design.lever_factor]
    bounds = [0.3, 1.0]

    [design.F_cyl]              # fixed at a value
    value = 3000.0

    [objective]
    maximize = "brake_force"    # mean steady brake force over the envelope grid

    [constraints]
    margin = 0.5                # max Re lambda <= -margin (1/s) at every grid point
    stop_contact = true         # no lost stop contact in the braking scenario
    pareto_margins = [0.0, 0.5, 1.0, 2.0, 3.0]

    [active]                    # the active alternatives and their actuator limits
    controllers = ["lqr-pressure", "robust-pressure"]
    p_max_bar = 10.0
    dp_max_bar_s = 50.0

Axes take a list or ``{range = [lo, hi], n = N}`` / ``step`` as in study files. Every
error is a :class:`~mtbctl.study.errors.StudyError` naming the file, line, key, value and
the valid range or choices.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mtbctl.study.spec import _axis_values, _params
from mtbctl.study.toml_spec import (
    SpecContext,
    check_keys,
    parse_toml,
    read_spec_file,
    table_of,
)
from plant.designs import Design, netlist_for
from plant.errors import ModelError, ParameterError
from plant.friction import MU_FIT_LEVELS
from plant.lever4_design import DESIGN_VARIABLES
from plant.presets import PRESETS

__all__ = ["ACTIVE_CONTROLLERS", "EnvelopeSpec", "Variable", "load_envelope",
           "parse_envelope"]

SCHEMA_VERSION = 1
"""Version of the envelope-file format (part of the hash)."""

ACTIVE_CONTROLLERS: dict[str, str] = {
    "lqr-pressure": "fixed-gain discrete LQR on the four individual cylinders (20 km/h, "
                    "mean mu)",
    "scheduled-pressure": "LQR scheduled over speed on mean mu (controllers/scheduling.py)",
    "robust-pressure": "multi-model (scenario) state feedback stabilising every grid "
                       "point (controllers/robust.py)",
    "hinf-pressure": "H-infinity state feedback with the LQR's weights, input and envelope "
                     "disturbance channels, checked on the same grid (controllers/hinf.py)",
    "mpc-pressure": "constrained MPC with the valve's rate band and pressure range "
                    "(controllers/mpc.py); linear check with its unconstrained law",
}
"""Active alternatives the optimiser can report beside the passive optimum."""

_TOP = ("envelope", "params", "frame_params", "design", "objective", "constraints",
        "active", "report")
_ENV = ("name", "description", "preset", "frame_preset", "speed_kmh", "mu_levels",
        "e_z_mm", "seed")
_VAR = ("bounds", "start", "value")
_BOUNDS: dict[str, tuple[float, float]] = {
    "stiffness_factor": (0.1, 10.0),
    "lever_factor": (0.05, 2.0),
    "F_cyl": (0.0, 20000.0),
    "u_src": (1.0, 400.0),
}
"""Physically sensible range of each design variable (the bounds must lie inside)."""
_SPEED_RANGE = (0.5, 200.0)
_EZ_RANGE = (0.0, 2.0)


@dataclass(frozen=True)
class Variable:
    """A continuous design variable: free within bounds, or fixed.

    Attributes
    ----------
    name : str
        One of :data:`plant.lever4_design.DESIGN_VARIABLES`.
    lower, upper : float
        Bounds (SI; equal when fixed).
    start : float
        Start of the optimisation (the original design's value by default).
    """

    name: str
    lower: float
    upper: float
    start: float

    @property
    def fixed(self) -> bool:
        """True when the variable cannot move."""
        return self.lower == self.upper


@dataclass(frozen=True)
class EnvelopeSpec:
    """A validated envelope file (see the module docstring).

    Attributes
    ----------
    name, description : str
        Name and free text.
    preset, frame_preset : str
        Presets of the lever model (optimisation) and of the flexible frame
        (verification).
    params, frame_params : dict
        Overrides of the two presets.
    speeds_kmh : tuple of float
        Speed grid (km/h).
    mu_levels : tuple of str
        Friction characteristics (2.3).
    e_z_mm : tuple of float
        Pick-up welding offsets (mm) of the frame verification (the lever model has no
        e_z).
    wirings : tuple of str
        Discrete wiring choices (netlist names or groupings).
    variables : dict of str to Variable
        Continuous design variables in :data:`DESIGN_VARIABLES` order.
    maximize : str
        Objective (``brake_force``).
    margin : float
        Required stability margin (1/s): max Re lambda <= -margin.
    pareto_margins : tuple of float
        Margins at which the Pareto front brake force vs margin is computed.
    stop_contact : bool
        Check that no stop contact is lost in the braking scenario.
    active : dict
        ``controllers`` (names of :data:`ACTIVE_CONTROLLERS`), ``p_max_bar`` and
        ``dp_max_bar_s`` (the valve limits of the MPC alternative; the linear envelope
        check of the LQR alternatives does not see limits).
    seed : int
        Seed of the nonlinear checks (sensor noise).
    report : dict
        Report options (title); not part of the hash.
    source, path : str
        File text and path.
    """

    name: str
    description: str
    preset: str
    frame_preset: str
    params: dict[str, Any]
    frame_params: dict[str, Any]
    speeds_kmh: tuple[float, ...]
    mu_levels: tuple[str, ...]
    e_z_mm: tuple[float, ...]
    wirings: tuple[str, ...]
    variables: dict[str, Variable]
    maximize: str
    margin: float
    pareto_margins: tuple[float, ...]
    stop_contact: bool
    active: dict[str, Any]
    seed: int = 0
    report: dict = field(default_factory=dict)
    source: str = ""
    path: str | None = None

    def canonical(self) -> dict[str, Any]:
        """Everything that determines the results (hash input)."""
        return {
            "schema": SCHEMA_VERSION, "kind": "envelope", "name": self.name,
            "preset": self.preset, "frame_preset": self.frame_preset,
            "params": self.params, "frame_params": self.frame_params,
            "speeds_kmh": list(self.speeds_kmh), "mu_levels": list(self.mu_levels),
            "e_z_mm": list(self.e_z_mm), "wirings": list(self.wirings),
            "variables": {k: [v.lower, v.upper, v.start] for k, v in self.variables.items()},
            "maximize": self.maximize, "margin": self.margin,
            "pareto_margins": list(self.pareto_margins), "stop_contact": self.stop_contact,
            "active": self.active, "seed": self.seed,
        }

    @property
    def hash(self) -> str:
        """SHA-256 of the canonical JSON (hex)."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def free(self) -> tuple[str, ...]:
        """Names of the variables the optimiser moves."""
        return tuple(k for k, v in self.variables.items() if not v.fixed)

    def baseline_design(self) -> Design:
        """The original design (first wiring ``original`` if listed, factors 1)."""
        return Design("original", "original design", netlist="original")


def load_envelope(path: str | Path) -> EnvelopeSpec:
    """Read and validate the envelope file at ``path`` (raises :class:`StudyError`)."""
    return parse_envelope(read_spec_file(path, "envelope"), str(path))


def _number(ctx: SpecContext, value: Any, lo: float, hi: float, *key: str,
            unit: str = "") -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
            value):
        raise ctx.error(f"must be a number, got {value!r}", *key)
    if not lo <= value <= hi:
        raise ctx.error(f"= {value!r}{unit} is outside its allowed range [{lo}, {hi}]", *key)
    return float(value)


def _grid(ctx: SpecContext, raw: Any, name: str, lo: float, hi: float, unit: str,
          *key: str) -> tuple[float, ...]:
    spec = {"values": raw} if isinstance(raw, list) else raw
    if not isinstance(spec, Mapping):
        raise ctx.error("must be a list or a table {range = [lo, hi], n = N}", *key)
    spec = dict(spec)
    check_keys(ctx, spec, ("values", "range", "n", "step", "scale"), key)
    values = _axis_values(ctx, name, spec, 0, key)
    if not values:
        raise ctx.error("is empty", *key)
    for v in values:
        _number(ctx, v, lo, hi, *key, unit=unit)
    return tuple(sorted(float(v) for v in values))


def _names(ctx: SpecContext, raw: Any, valid, *key: str) -> tuple[str, ...]:
    value = [raw] if isinstance(raw, str) else raw
    if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value):
        raise ctx.error(f"must be a non-empty list of names, got {raw!r}", *key,
                        choices=valid)
    for v in value:
        if v not in valid:
            raise ctx.error(f"{v!r} is unknown", *key, choices=valid)
    if len(set(value)) != len(value):
        raise ctx.error(f"lists a name twice: {value!r}", *key)
    return tuple(value)


def _variables(ctx: SpecContext, design: Mapping,
               defaults: dict[str, float]) -> dict[str, Variable]:
    out = {}
    for name in DESIGN_VARIABLES:
        lo_ok, hi_ok = _BOUNDS[name]
        key = ("design", name)
        raw = design.get(name, {"value": defaults[name]})
        if isinstance(raw, int | float) and not isinstance(raw, bool):
            raw = {"value": raw}
        if not isinstance(raw, Mapping):
            raise ctx.error("must be a table with bounds = [lo, hi] (and start) or value",
                            *key, choices=_VAR)
        check_keys(ctx, raw, _VAR, key)
        if ("value" in raw) == ("bounds" in raw):
            raise ctx.error("give exactly one of value or bounds", *key, choices=_VAR)
        if "value" in raw:
            if "start" in raw:
                raise ctx.error("start goes with bounds, not with value", *key, "start")
            v = _number(ctx, raw["value"], lo_ok, hi_ok, *key, "value")
            out[name] = Variable(name, v, v, v)
            continue
        b = raw["bounds"]
        if not isinstance(b, list) or len(b) != 2:
            raise ctx.error(f"must be [lower, upper], got {b!r}", *key, "bounds")
        lo = _number(ctx, b[0], lo_ok, hi_ok, *key, "bounds")
        hi = _number(ctx, b[1], lo_ok, hi_ok, *key, "bounds")
        if not lo < hi:
            raise ctx.error(f"lower {lo} must be below upper {hi}", *key, "bounds")
        start = raw.get("start", min(max(defaults[name], lo), hi))
        start = _number(ctx, start, lo, hi, *key, "start")
        out[name] = Variable(name, lo, hi, start)
    return out


def parse_envelope(source: str, path: str | None = None) -> EnvelopeSpec:
    """Parse and validate envelope TOML text (format: module docstring)."""
    ctx = SpecContext(source, path)
    data = parse_toml(source, path)
    check_keys(ctx, data, _TOP, ())
    env = table_of(ctx, data, "envelope")
    check_keys(ctx, env, _ENV, ("envelope",))
    name = env.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.\-]+", name or ""):
        raise ctx.error(f"must be a name of letters, digits, '_', '-', '.', got {name!r}",
                        "envelope", "name")
    presets = {}
    for key, default in (("preset", "thesis-ch5-lever4"), ("frame_preset", "thesis-ch5-frame")):
        val = env.get(key, default)
        if val not in PRESETS:
            raise ctx.error(f"preset {val!r} is unknown", "envelope", key, choices=PRESETS)
        presets[key] = val
    speeds = _grid(ctx, env.get("speed_kmh", {"range": [3.0, 100.0], "n": 12}), "speed_kmh",
                   *_SPEED_RANGE, " km/h", "envelope", "speed_kmh")
    mu_levels = _names(ctx, env.get("mu_levels", list(MU_FIT_LEVELS)), list(MU_FIT_LEVELS),
                       "envelope", "mu_levels")
    ez = _grid(ctx, env.get("e_z_mm", [0.0, 0.47, 1.0]), "e_z", *_EZ_RANGE, " mm",
               "envelope", "e_z_mm")
    seed = env.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ctx.error(f"must be an integer >= 0, got {seed!r}", "envelope", "seed")
    params = _params(ctx, data.get("params", {"v_eps": 0.0}), presets["preset"])
    frame_params = _params(ctx, data.get("frame_params", {}), presets["frame_preset"])
    for k in ("speed_kmh", "mu_level"):
        for where, table in (("params", params), ("frame_params", frame_params)):
            if k in table:
                raise ctx.error(f"{k} is an envelope axis: set it in [envelope]", where, k)
    try:
        lever = PRESETS[presets["preset"]].replace(**params)
    except (ParameterError, ModelError) as exc:
        raise ctx.error(str(exc), "params") from None

    design = table_of(ctx, data, "design")
    check_keys(ctx, design, ("wiring", *DESIGN_VARIABLES), ("design",))
    wir = design.get("wiring", ["original"])
    wir = [wir] if isinstance(wir, str) else wir
    if not isinstance(wir, list) or not wir or not all(isinstance(w, str) for w in wir):
        raise ctx.error(f"must be a non-empty list of netlist names or groupings like "
                        f"'A+B,C+D', got {wir!r}", "design", "wiring")
    for w in wir:
        try:
            netlist_for(Design("w", "", netlist=w))
        except ModelError as exc:
            raise ctx.error(str(exc), "design", "wiring",
                            choices=("original", "d3", "parallel4", "A+B,C+D")) from None
    if len(set(wir)) != len(wir):
        raise ctx.error(f"lists a wiring twice: {wir!r}", "design", "wiring")
    defaults = {"stiffness_factor": 1.0, "lever_factor": 1.0,
                "F_cyl": float(lever.F_cyl), "u_src": float(lever.u_src)}
    variables = _variables(ctx, design, defaults)

    obj = table_of(ctx, data, "objective")
    check_keys(ctx, obj, ("maximize",), ("objective",))
    maximize = obj.get("maximize", "brake_force")
    if maximize != "brake_force":
        raise ctx.error(f"{maximize!r} is unknown", "objective", "maximize",
                        choices=("brake_force",))

    con = table_of(ctx, data, "constraints")
    check_keys(ctx, con, ("margin", "stop_contact", "pareto_margins"), ("constraints",))
    margin = _number(ctx, con.get("margin", 0.5), 0.0, 50.0, "constraints", "margin",
                     unit=" 1/s")
    pm = con.get("pareto_margins", [0.0, 0.5, 1.0, 2.0])
    if not isinstance(pm, list) or not pm:
        raise ctx.error(f"must be a non-empty list of margins (1/s), got {pm!r}",
                        "constraints", "pareto_margins")
    pareto = tuple(sorted({_number(ctx, v, 0.0, 50.0, "constraints", "pareto_margins",
                                   unit=" 1/s") for v in pm} | {margin}))
    stop_contact = con.get("stop_contact", True)
    if not isinstance(stop_contact, bool):
        raise ctx.error(f"must be true or false, got {stop_contact!r}", "constraints",
                        "stop_contact")

    act = table_of(ctx, data, "active")
    check_keys(ctx, act, ("controllers", "p_max_bar", "dp_max_bar_s"), ("active",))
    active = {
        "controllers": list(_names(ctx, act.get("controllers", ["lqr-pressure",
                                                                "robust-pressure"]),
                                   list(ACTIVE_CONTROLLERS), "active", "controllers")),
        "p_max_bar": _number(ctx, act.get("p_max_bar", 10.0), 1.0, 100.0, "active",
                             "p_max_bar", unit=" bar"),
        "dp_max_bar_s": _number(ctx, act.get("dp_max_bar_s", 50.0), 1.0, 1e5, "active",
                                "dp_max_bar_s", unit=" bar/s"),
    }
    report = table_of(ctx, data, "report")
    check_keys(ctx, report, ("title",), ("report",))
    desc = env.get("description", "")
    if not isinstance(desc, str):
        raise ctx.error(f"must be a string, got {desc!r}", "envelope", "description")
    return EnvelopeSpec(
        name=name, description=desc, preset=presets["preset"],
        frame_preset=presets["frame_preset"], params=params, frame_params=frame_params,
        speeds_kmh=speeds, mu_levels=mu_levels, e_z_mm=ez, wirings=tuple(wir),
        variables=variables, maximize=maximize, margin=margin, pareto_margins=pareto,
        stop_contact=stop_contact, active=active, seed=seed, report=report,
        source=source, path=path,
    )
