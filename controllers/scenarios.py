"""Scenario catalogue of the evaluation harness (controllers/evaluation.py).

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
e_z = 0.47 mm; a stop counts as open below 1 % of its steady force.
"""

from __future__ import annotations

from dataclasses import dataclass

from plant.errors import ModelError
from plant.params import BrakeParams
from plant.units import kmh_to_ms

__all__ = [
    "FRAME_MODELS",
    "SCENARIOS",
    "Scenario",
    "check_scenario_model",
    "design_params",
    "scenario_by_name",
    "scenario_params",
]


@dataclass(frozen=True)
class Scenario:
    """A named evaluation scenario (see the module docstring).

    Attributes
    ----------
    name, description : str
        Name and one-line description.
    kind : {"constant", "braking"}
        Constant speed or braking with a prescribed speed ramp.
    v0_kmh : float
        (Initial) speed (km/h).
    friction : {"preset", "fit"}
        Keep the preset's friction law (Table 4.1 linear law) or use the fit (2.3).
    mu_level : str
        Fit level of the scenario (the plant).
    start : {"limit_cycle", "kick"}
        Initial state: on the open-loop limit cycle, or the steady state with a kick.
    kick : float
        Initial deflection added to alpha (rad).
    t_end : float
        Duration (s) for constant speed.
    eval_from : float
        Metric window start (s).
    decel : float
        Deceleration (m/s^2) of braking scenarios.
    v_end_kmh : float
        Speed at which a braking run ends (brake released), km/h.
    design_v_kmh : float or None
        Design speed of fixed-gain controllers (None: the scenario's speed).
    e_z : float or None
        Pick-up welding height (m) of the plant in the run (frame scenarios); None keeps
        the parameter set's. Designs stay at the parameter set's e_z (0.47 mm in
        ``thesis-ch5-frame``).
    family : {"lever", "frame"}
        Model family the scenario is written for (``frame``: the ``four-magnet``
        flexible frame; its initial state is a nudge along a labelled mode, ``kick`` is
        then the lateral amplitude at A1 in m).
    """

    name: str
    description: str
    kind: str = "constant"
    v0_kmh: float = 7.2
    friction: str = "preset"
    mu_level: str = "mean"
    start: str = "kick"
    kick: float = 5e-3
    t_end: float = 4.0
    eval_from: float = 0.0
    decel: float = 1.6
    v_end_kmh: float = 3.0
    design_v_kmh: float | None = None
    e_z: float | None = None
    family: str = "lever"


SCENARIOS: dict[str, Scenario] = {
    "nominal": Scenario("nominal", "Table 4.1, 2 m/s constant, started on the limit cycle",
                        start="limit_cycle", t_end=4.0, eval_from=2.0),
    "const20": Scenario("const20", "constant 20 km/h, fit (2.3) mean mu, 5 mrad kick",
                        v0_kmh=20.0, friction="fit", t_end=5.0, eval_from=2.5),
    **{
        f"brake-{lvl}": Scenario(
            f"brake-{lvl}", f"braking 43.2 -> 3 km/h at 1.6 m/s^2, {lvl} mu (designs: mean)",
            kind="braking", v0_kmh=43.2, friction="fit", mu_level=lvl, kick=1e-3,
            design_v_kmh=20.0,
        )
        for lvl in ("high", "mean", "low")
    },
    "brake70-mean": Scenario(
        "brake70-mean", "braking 70 -> 3 km/h at 1.6 m/s^2, mean mu (the whole 5-70 km/h "
        "range of the scheduling claim)", kind="braking", v0_kmh=70.0, friction="fit",
        mu_level="mean", kick=1e-3, design_v_kmh=20.0,
    ),
    **{
        f"frame-brake-ez{tag}": Scenario(
            f"frame-brake-ez{tag}", f"four-magnet frame: braking 43.2 -> 3 km/h at 1.6 m/s^2, "
            f"mean mu, e_z = {ez * 1e3:.2f} mm, 0.1 mm asym2 nudge (designs: 20 km/h, "
            "0.47 mm)", kind="braking", v0_kmh=43.2, friction="fit", mu_level="mean",
            start="mode", kick=1e-4, design_v_kmh=20.0, e_z=ez, family="frame",
        )
        for tag, ez in (("045", 0.45e-3), ("080", 0.8e-3))
    },
    "frame-const20-ez047": Scenario(
        "frame-const20-ez047", "four-magnet frame: constant 20 km/h, mean mu, e_z = 0.47 mm, "
        "0.1 mm asym2 nudge, 0.5 s (short, for tests)", v0_kmh=20.0, friction="fit",
        start="mode", kick=1e-4, t_end=0.5, eval_from=0.0, e_z=0.47e-3, family="frame",
    ),
}
"""The scenario set. ``frame-*`` scenarios run only on the ``four-magnet`` model, the
others only on the lever models."""

FRAME_MODELS = ("four-magnet",)
"""Models of the flexible-frame family (scenarios with ``family="frame"``)."""


def scenario_by_name(name: str) -> Scenario:
    """Return the named scenario; the error lists the valid names."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ModelError(
            f"scenario {name!r} is unknown; expected one of {', '.join(SCENARIOS)}"
        ) from None


def _fit_params(params: BrakeParams, v: float, level: str) -> BrakeParams:
    return params.replace(friction_law="fit", mu_level=level, v_eps=max(params.v_eps, 0.05),
                          v=float(v))


def scenario_params(params: BrakeParams, sc: Scenario) -> BrakeParams:
    """Plant parameters of the scenario at its initial speed."""
    v0 = kmh_to_ms(sc.v0_kmh)
    if sc.e_z is not None:
        params = params.replace(e_z=float(sc.e_z))
    if sc.friction == "fit":
        return _fit_params(params, v0, sc.mu_level)
    return params.replace(v=v0) if sc.kind == "braking" else params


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
    """Parameters of the design point of fixed-gain controllers for ``sc``."""
    v = kmh_to_ms(sc.design_v_kmh if sc.design_v_kmh is not None else sc.v0_kmh)
    if sc.friction == "fit":
        return _fit_params(params, v, "mean")
    return params.replace(v=v) if sc.design_v_kmh is not None else params
