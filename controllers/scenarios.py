"""Scenario catalogue of the evaluation harness (controllers/evaluation.py).

The entries are :class:`plant.scenarios.Scenario` objects (the suite's one scenario
type, SI units); :func:`plant.scenarios.scenario_params` gives their plant parameters.

Scenarios (:data:`SCENARIOS`):

- ``nominal``: Table 4.1 (preset thesis-ch4, linear friction law, 2 m/s constant),
  started on the limit cycle (10 s open-loop pre-run from a kicked steady state); 4 s,
  metrics over the last 2 s; designs at the same point;
- ``const20``: constant 20 km/h, friction fit (2.3) mean level, started from the steady
  state with a 5 mrad kick; 5 s, metrics over the last 2.5 s; designs there;
- ``brake-high``, ``brake-mean``, ``brake-low``: braking 43.2 -> 3 km/h at 1.6 m/s^2
  (43.2 -> 0 km/h in 7.5 s as thesis Fig. 5.5) with the fit at that level, the brake
  already active at the steady state at 43.2 km/h (activation transient excluded) with a
  1 mrad kick (opposite on the second magnet of a double model); metrics over the whole
  run. Actuator metrics (u_*, p_*, saturated_s) always cover the whole run, the
  transient included. Fixed-gain designs are made at 20 km/h on MEAN mu (so high/low mu are
  off-design), scheduled ones along mean mu(v);
- ``brake70-mean``: the same from 70 km/h (mean mu).

Frame scenarios (``family="frame"``, only on the ``four-magnet`` flexible frame, preset
thesis-ch5-frame, one valve + cylinder per corner): ``frame-brake-ez045``,
``frame-brake-ez080`` (braking 43.2 -> 3 km/h at 1.6 m/s^2, mean mu, pick-up welding
e_z = 0.45 / 0.8 mm, started in the braking steady state (continued in speed from
20 km/h) nudged by 0.1 mm along asym2 as plant/frame/manoeuvre.py) and
``frame-const20-ez047`` (20 km/h, 0.5 s, for tests); designs at 20 km/h, mean mu,
e_z = 0.47 mm; a stop counts as open below 1 % of its steady force. The same braking
run on the rest of the e_z / mu envelope (:data:`FRAME_ENVELOPE`, for checks off the
table's four cells): ``frame-brake-ez020-low``, ``frame-brake-ez060-high``,
``frame-brake-ez100-high``, ``frame-brake-ez100-low``. Extra checks of trained
policies beyond both sets (:data:`FRAME_CHECKS`, ``frame-check-*``): e_z 0.3 mm high mu,
0 mm low mu, 0.45 mm high mu at 2.0 m/s^2, 0.7 mm mean mu at 1.2 m/s^2.
"""

from __future__ import annotations

import dataclasses

from plant.errors import ModelError, unknown_choice
from plant.params import BrakeParams
from plant.scenarios import Scenario, scenario_params
from plant.units import kmh_to_ms, ms_to_kmh

__all__ = [
    "FRAME_CHECKS",
    "FRAME_ENVELOPE",
    "FRAME_MODELS",
    "MODIFIERS",
    "SCENARIOS",
    "Scenario",
    "check_scenario_model",
    "design_params",
    "scenario_by_name",
    "split_scenario_list",
]


_KMH3 = kmh_to_ms(3.0)
_KMH20 = kmh_to_ms(20.0)


def _frame_brake(name: str, ez: float, lvl: str, decel: float = 1.6) -> Scenario:
    """The frame braking run at pick-up welding offset ``ez`` (m) and friction level
    ``lvl``: 43.2 -> 3 km/h at ``decel`` (m/s^2) from a 0.1 mm asym2 nudge."""
    return Scenario(
        name, f"four-magnet frame: braking 43.2 -> 3 km/h at {decel:g} m/s^2, {lvl} mu, "
        f"e_z = {ez * 1e3:.2f} mm, 0.1 mm asym2 nudge (designs: 20 km/h, mean mu, 0.47 mm)",
        v0=kmh_to_ms(43.2), decel=decel, v_end=_KMH3, mu_level=lvl, start="mode", kick=1e-4,
        design_v=_KMH20, e_z=ez, family="frame", v_off=None)


FRAME_CHECKS_SPEC: tuple[tuple[str, float, str, float], ...] = (
    ("frame-check-ez030-high", 0.3e-3, "high", 1.6),
    ("frame-check-ez000-low", 0.0, "low", 1.6),
    ("frame-check-ez045-high-d20", 0.45e-3, "high", 2.0),
    ("frame-check-ez070-mean-d12", 0.7e-3, "mean", 1.2),
)
"""(name, e_z m, mu level, deceleration m/s^2) of the extra frame checks."""

SCENARIOS: dict[str, Scenario] = {
    "nominal": Scenario("nominal", "Table 4.1, 2 m/s constant, started on the limit cycle",
                        kind="constant", v0=None, friction="preset", start="limit_cycle",
                        t_end=4.0, eval_from=2.0),
    "const20": Scenario("const20", "constant 20 km/h, fit (2.3) mean mu, 5 mrad kick",
                        kind="constant", v0=_KMH20, start="kick", kick=5e-3, t_end=5.0,
                        eval_from=2.5),
    **{
        f"brake-{lvl}": Scenario(
            f"brake-{lvl}", f"braking 43.2 -> 3 km/h at 1.6 m/s^2, {lvl} mu (designs: mean)",
            v0=kmh_to_ms(43.2), decel=1.6, v_end=_KMH3, mu_level=lvl, start="kick",
            kick=1e-3, design_v=_KMH20, v_off=None,
        )
        for lvl in ("high", "mean", "low")
    },
    "brake70-mean": Scenario(
        "brake70-mean", "braking 70 -> 3 km/h at 1.6 m/s^2, mean mu (the whole 5-70 km/h "
        "range of the scheduling claim)", v0=kmh_to_ms(70.0), decel=1.6, v_end=_KMH3,
        mu_level="mean", start="kick", kick=1e-3, design_v=_KMH20, v_off=None,
    ),
    **{
        name: _frame_brake(name, ez, lvl)
        for name, ez, lvl in (
            # the evaluation table: e_z 0.45 / 0.8 mm, mean / high mu
            *((f"frame-brake-ez{tag}{'' if lvl == 'mean' else '-' + lvl}", ez, lvl)
              for tag, ez in (("045", 0.45e-3), ("080", 0.8e-3)) for lvl in ("mean", "high")),
            # the envelope runs off the table
            *((f"frame-brake-ez{round(ez * 1e5):03d}-{lvl}", ez, lvl)
              for ez, lvl in ((0.2e-3, "low"), (0.6e-3, "high"), (1.0e-3, "high"),
                              (1.0e-3, "low"))),
        )
    },
    # extra checks of trained frame policies, off the table and off the envelope set
    # (not part of either: settings no policy was selected on)
    **{
        name: _frame_brake(name, ez, lvl, dec)
        for name, ez, lvl, dec in FRAME_CHECKS_SPEC
    },
    "frame-const20-ez047": Scenario(
        "frame-const20-ez047", "four-magnet frame: constant 20 km/h, mean mu, e_z = 0.47 mm, "
        "0.1 mm asym2 nudge, 0.5 s (short, for tests)", kind="constant", v0=_KMH20,
        start="mode", kick=1e-4, t_end=0.5, eval_from=0.0, e_z=0.47e-3, family="frame",
    ),
}
"""The scenario set (:class:`plant.scenarios.Scenario`, SI). ``frame-*`` scenarios run
only on the ``four-magnet`` model, the others only on the lever models."""

FRAME_ENVELOPE: tuple[str, ...] = ("frame-brake-ez020-low", "frame-brake-ez060-high",
                                   "frame-brake-ez100-high", "frame-brake-ez100-low")
"""Frame braking runs on the e_z / mu envelope beyond the four-magnet table's cells."""

FRAME_CHECKS: tuple[str, ...] = tuple(n for n, *_ in FRAME_CHECKS_SPEC)
"""Extra frame braking runs for checks of trained policies on settings outside the
table and the envelope set (e_z 0.3 mm high mu, 0 mm low mu, 0.45 mm high mu at
2.0 m/s^2, 0.7 mm mean mu at 1.2 m/s^2); not part of the table's worst case."""

FRAME_MODELS = ("four-magnet",)
"""Models of the flexible-frame family (scenarios with ``family="frame"``)."""


MODIFIERS: dict[str, tuple[str, float, float, float, str]] = {
    "e_z_mm": ("e_z", 1e-3, 0.0, 10.0, "mm"),
    "v0_kmh": ("v0", kmh_to_ms(1.0), 1.0, 200.0, "km/h"),
    "decel": ("decel", 1.0, 0.05, 5.0, "m/s^2"),
    "v_end_kmh": ("v_end", kmh_to_ms(1.0), 0.0, 200.0, "km/h"),
    "kick": ("kick", 1.0, 0.0, 0.01, "rad, or m along the mode of a 'mode' start"),
    "t_end_s": ("t_end", 1.0, 0.01, 120.0, "s"),
}
"""Numeric scenario modifiers of ``NAME:key=value,...`` (:func:`scenario_by_name`):
key -> (Scenario field, factor to SI, smallest, largest value in the key's unit, unit).
``mu=high|mean|low`` sets the friction level."""

MU_LEVELS = ("high", "mean", "low")


def _modified(base: Scenario, spec: str, name: str) -> Scenario:
    """``base`` with the modifiers ``spec`` (``key=value,...``, see :data:`MODIFIERS`)."""
    changes: dict = {}
    shown = []
    for item in filter(None, (part.strip() for part in spec.split(","))):
        key, eq, text = (t.strip() for t in item.partition("="))
        if not eq or not text:
            raise ModelError(f"scenario modifier {item!r} in {name!r} needs the form "
                             "key=value")
        if key == "mu":
            if base.friction != "fit":
                raise ModelError(f"scenario modifier mu in {name!r}: {base.name!r} runs the "
                                 "parameter set's own friction law, which has no levels")
            if text not in MU_LEVELS:
                raise unknown_choice(f"scenario modifier mu in {name!r}:", text, MU_LEVELS)
            changes["mu_level"] = text
            shown.append(f"{text} mu")
            continue
        if key not in MODIFIERS:
            raise unknown_choice(f"scenario modifier in {name!r}:", key,
                                 (*MODIFIERS, "mu"))
        field, factor, lo, hi, unit = MODIFIERS[key]
        try:
            value = float(text)
        except ValueError:
            raise ModelError(f"scenario modifier {key} = {text!r} in {name!r} is not a "
                             "number") from None
        if not lo <= value <= hi:  # also refuses nan
            raise ModelError(f"scenario modifier {key} = {text} in {name!r} is out of range "
                             f"[{lo:g}, {hi:g}] ({unit})")
        changes[field] = value * factor
        shown.append(f"{key} = {value:g}")
    if not changes:
        raise ModelError(f"scenario {name!r} has an empty modifier list after ':'")
    if "e_z" in changes and base.family != "frame":
        raise ModelError(f"scenario modifier e_z_mm in {name!r}: e_z (pick-up welding) "
                         "exists on the frame scenarios only (frame-*)")
    if "t_end" in changes and base.kind != "constant":
        raise ModelError(f"scenario modifier t_end_s in {name!r}: only constant-speed "
                         "scenarios have a duration (braking runs end at v_end_kmh)")
    sc = dataclasses.replace(base, name=name, description=f"{base.description}; "
                             f"modified: {', '.join(shown)}", **changes)
    if sc.kind == "braking" and sc.v0 is not None and not sc.v_end < sc.v0:
        raise ModelError(f"scenario {name!r}: v_end_kmh = {ms_to_kmh(sc.v_end):g} must be below "
                         f"the initial speed {ms_to_kmh(sc.v0):g} km/h")
    return sc


def split_scenario_list(text: str) -> list[str]:
    """Split a comma-separated list of scenario names that may carry modifiers:
    ``"a,b:mu=high,decel=2,c"`` -> ``["a", "b:mu=high,decel=2", "c"]`` (a ``key=value``
    part belongs to the name before it)."""
    out: list[str] = []
    for part in (p.strip() for p in text.split(",")):
        if "=" in part and ":" not in part and out and ":" in out[-1]:
            out[-1] += f",{part}"
        elif part:
            out.append(part)
    return out


def scenario_by_name(name: str) -> Scenario:
    """Return the named scenario, optionally modified: ``NAME:key=value,...``.

    Modifiers (:data:`MODIFIERS`, units in the key): ``e_z_mm`` (frame scenarios),
    ``mu`` (high, mean, low), ``v0_kmh``, ``decel`` (m/s^2), ``v_end_kmh``, ``kick``
    (the start's unit) and ``t_end_s`` (constant-speed scenarios), e.g.
    ``frame-brake-ez045:e_z_mm=0.3,mu=high,decel=2``. Designs stay at the base
    scenario's design point. Errors name the modifier, the value and the allowed range.
    """
    base_name, colon, spec = name.partition(":")
    try:
        base = SCENARIOS[base_name.strip()]
    except KeyError:
        raise unknown_choice("scenario", base_name, SCENARIOS,
                             extra=" (optionally NAME:key=value,...)") from None
    return _modified(base, spec, name) if colon else base


def check_scenario_model(sc: Scenario, model_name: str) -> None:
    """Raise ModelError if the scenario is not written for the model's family."""
    frame = model_name in FRAME_MODELS
    if frame != (sc.family == "frame"):
        names = [n for n, s in SCENARIOS.items() if (s.family == "frame") == frame]
        raise ModelError(
            f"scenario {sc.name!r} is for the {sc.family} models, not for {model_name!r}; "
            f"scenarios for {model_name!r}: {', '.join(names)}"
        )


def design_params(params: BrakeParams, sc: Scenario) -> BrakeParams:
    """Parameters of the design point of fixed-gain controllers for ``sc``: the
    scenario's plant (:func:`plant.scenarios.scenario_params`, without its e_z: designs
    stay at the parameter set's) at the design speed, on MEAN mu."""
    base = scenario_params(params, dataclasses.replace(sc, e_z=None, mu_level="mean"))
    if sc.design_v is None:
        return base
    return base.replace(v=float(sc.design_v))
