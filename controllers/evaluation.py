"""Evaluation harness: any controller or passive design on named scenarios.

Every run is a nonlinear closed-loop simulation (plant/simulate.py, zero-order hold at
the controller's sample time) of the actuated model (plant/actuators.py: the common
voltage supply AND one pneumatic cylinder per magnet on the single and double models),
so every controller acts on the same plant; inputs a controller does not use stay at
their nominal value. A common supply cannot reach the asymmetric mode of a double model,
so voltage-only designs there are rejected as not stabilisable. Measurements carry
seeded sensor noise (plant/sensors.py; ``noise=False`` for ideal measurements). Each
run is paired with the uncontrolled ``baseline`` (controller ``none``) from the same
initial state and evaluated with the metric set of plant/metrics.py, plus the
closed-loop max Re(lambda) over the speed range (linear analysis of the same controller
on the plant linearised along mean mu(v) at 5-70 km/h).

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

Controllers (:data:`CONTROLLERS`): ``none``, ``virtual-damper``, ``lqr-voltage``,
``lqr-pressure``, ``lqr-both``, ``lqr-voltage-ct`` (continuous design, evaluated with
the same 1 ms zero-order hold as the discrete ones), ``lqg-voltage``, ``lqg-pressure``
(both measuring coil current + brake force only), ``scheduled-voltage``,
``scheduled-both``, ``scheduled-pressure``, the washout variants ``*-hp``
(controllers/washout.py: only the vibration part of the measurements is fed back), and
on the four-magnet models passive + active ``design-dX+CONTROLLER``, and the passive
designs ``design-d1``, ``design-d2`` (uncontrolled,
parameters changed by plant/designs.py on the chapter-3 models) and ``design-d3``
(structural variants of the four-magnet models, where the default preset is
``thesis-ch5-lever4``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from controllers.baselines import NominalInput, design_none, design_virtual_damper
from controllers.errors import DesignError
from controllers.linear_plant import LinearPlant, build_plant, linear_plant
from controllers.lqr import StateFeedback, design_lqr, discretize
from controllers.observer import LQGController, design_lqg
from controllers.scheduling import ScheduledController, design_scheduled, params_at_speed
from controllers.washout import Washout
from plant.actuators import input_limits
from plant.designs import apply_lever_design, design_by_name
from plant.errors import ModelError
from plant.metrics import run_metrics
from plant.params import BrakeParams
from plant.presets import preset
from plant.schedules import ramp_to_zero
from plant.sensors import MeasuredController
from plant.simulate import SimResult, Simulator
from plant.symbolic import SymbolicModel
from plant.units import kmh_to_ms

__all__ = [
    "CONTROLLERS",
    "PASSIVE",
    "SCENARIOS",
    "EvalRun",
    "Scenario",
    "closed_loop_eigenvalues_s",
    "closed_loop_matrix",
    "closed_loop_max_re",
    "controller_lti",
    "default_params",
    "default_preset_name",
    "design_controller",
    "evaluate",
    "evaluate_many",
    "metrics_table",
    "robustness",
    "robustness_ez",
    "scenario_by_name",
    "split_combination",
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
        f"frame-brake-ez{tag}{'' if lvl == 'mean' else '-' + lvl}": Scenario(
            f"frame-brake-ez{tag}{'' if lvl == 'mean' else '-' + lvl}",
            f"four-magnet frame: braking 43.2 -> 3 km/h at 1.6 m/s^2, {lvl} mu, "
            f"e_z = {ez * 1e3:.2f} mm, 0.1 mm asym2 nudge (designs: 20 km/h, mean mu, "
            "0.47 mm)", kind="braking", v0_kmh=43.2, friction="fit", mu_level=lvl,
            start="mode", kick=1e-4, design_v_kmh=20.0, e_z=ez, family="frame",
        )
        for tag, ez in (("045", 0.45e-3), ("080", 0.8e-3)) for lvl in ("mean", "high")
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


# --- controllers ---------------------------------------------------------------------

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
for _n in ("lqr-voltage", "lqr-pressure", "lqr-both", "lqg-pressure"):
    CONTROLLERS[f"{_n}-hp"] = _hp(CONTROLLERS[_n])
"""Controller names -> factory(plant at the design point, model, design params, Ts)."""

INDIVIDUAL_MODELS = ("single", "double-series", "double-parallel", "four-magnet-lever",
                     "four-magnet-lever-counterphase", "four-magnet")
"""Models evaluated with one cylinder per magnet (plant.actuators.individual_base)."""

ACTUATOR_KEYS = ("u_rms", "du_rms", "u_min", "u_max", "p_rms_bar", "dp_rms_bar", "saturated_s")
"""Metrics evaluated over the whole run instead of the metric window."""

PASSIVE = ("design-d1", "design-d2", "design-d3")
"""Passive design variants evaluated uncontrolled (plant/designs.py): parameter factors
on the chapter-3 models, structural variants of the four-magnet models (d3 exists only
there)."""


def _structural(model_name: str) -> bool:
    return model_name.startswith("four-magnet")


def _as_sampled(c: StateFeedback, Ts: float) -> StateFeedback:
    """A continuous design run with a zero-order hold (documented in the name)."""
    c.sample_time = Ts
    c.name = "lqr-voltage-ct"
    c.design_info["evaluated_with_zoh_s"] = Ts
    return c


def _actuation(model_name: str, loop_sources: bool = False) -> str:
    """Individual cylinders on the chapter-3 lever models, a common one elsewhere;
    ``loop_sources``: one DC converter per electrical loop (``four-magnet`` only)."""
    if loop_sources:
        if model_name not in FRAME_MODELS:
            raise ModelError(f"loop_sources (one converter per loop) exists only for "
                             f"{', '.join(FRAME_MODELS)}, not for {model_name!r}")
        return "both-individual-per-loop"
    return "both-individual" if model_name in INDIVIDUAL_MODELS else "both"


def design_controller(name: str, model_name: str, params: BrakeParams,
                      scenario: Scenario | str = "nominal", sample_time: float = 1e-3,
                      design: str = "original", loop_sources: bool = False):
    """Design controller ``name`` for ``scenario``'s design point.

    ``loop_sources``: on the plant with one DC converter per electrical loop
    (``four-magnet``; inputs ``u_cmd_<loop>``, the alias ``voltage`` selects them all).

    Returns
    -------
    (controller, LinearPlant, SymbolicModel)
    """
    sc = scenario_by_name(scenario) if isinstance(scenario, str) else scenario
    if name not in CONTROLLERS:
        raise ModelError(
            f"controller {name!r} is unknown; expected one of "
            f"{', '.join([*CONTROLLERS, *PASSIVE])}"
        )
    p_d = design_params(params, sc)
    model = build_plant(model_name, p_d, _actuation(model_name, loop_sources), design)
    lp = linear_plant(model, p_d, design=design,
                      meta={"design_point": sc.name, "model_name": model_name})
    ctrl = CONTROLLERS[name](lp, model, p_d, sample_time)
    return ctrl, lp, model


# --- linear analysis -----------------------------------------------------------------

def controller_lti(ctrl, plant: LinearPlant, sample_time: float):
    """Discrete linear form of ``ctrl`` from measured deviations to input deviations.

    Returns ``(Ac, Bc, Cc, Dc, measurements, controlled)`` with
    xc+ = Ac xc + Bc dy, du_controlled = Cc xc + Dc dy, at ``plant``'s speed (for a
    scheduled controller the gains there).
    """
    if isinstance(ctrl, MeasuredController):
        ctrl = ctrl.controller
    if isinstance(ctrl, Washout):
        Ac, Bc, Cc, Dc, meas, ctl = controller_lti(ctrl.controller, plant, sample_time)
        return (*ctrl.lti((Ac, Bc, Cc, Dc)), meas, ctl)
    e = np.zeros((0, 0))
    if isinstance(ctrl, NominalInput):
        return e, np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)), (), ()
    if isinstance(ctrl, StateFeedback):
        return (e, np.zeros((0, len(ctrl.measurements))), np.zeros((len(ctrl.controlled), 0)),
                -ctrl.K, ctrl.measurements, ctrl.controlled)
    if isinstance(ctrl, ScheduledController):
        K, _, _ = ctrl.gains_at(plant.params.v)
        return (e, np.zeros((0, len(ctrl.state_names))), np.zeros((len(ctrl.controlled), 0)),
                -K, ctrl.state_names, ctrl.controlled)
    if isinstance(ctrl, LQGController):
        kd = ctrl.kalman
        Bc_ = kd.B[:, list(ctrl.controlled)]
        n = kd.F.shape[0]
        Fk = kd.F - Bc_ @ ctrl.K
        IMH = np.eye(n) - kd.M @ kd.H
        return (Fk @ IMH, Fk @ kd.M, -ctrl.K @ IMH, -ctrl.K @ kd.M, kd.measurements,
                ctrl.controlled)
    if hasattr(ctrl, "G"):
        return (e, np.zeros((0, len(ctrl.measurements))), np.zeros((len(ctrl.controlled), 0)),
                ctrl.G, ctrl.measurements, ctrl.controlled)
    raise ModelError(f"no linear form for controller {type(ctrl).__name__}")


def closed_loop_matrix(ctrl, plant: LinearPlant, sample_time: float = 1e-3) -> np.ndarray:
    """Discrete closed-loop system matrix of ``ctrl`` on the linearised ``plant``.

    The plant is discretised with a zero-order hold of ``sample_time`` (s) and closed
    with :func:`controller_lti`; the state is the plant state followed by the
    controller's own state (the observer of an LQG controller). Its eigenvalues ``z``
    map to the s-plane as ``log(z) / sample_time`` (1/s).
    """
    A, B, C = (np.asarray(m) for m in (plant.sys.A, plant.sys.B, plant.sys.C))
    Ad, Bd = discretize(A, B, sample_time)
    Ac, Bc, Cc, Dc, meas, ctl = controller_lti(ctrl, plant, sample_time)
    if not ctl:
        return Ad
    n = A.shape[0]
    Cy = C[[plant.output_names.index(m) for m in meas]]
    Bu = Bd[:, list(ctl)]
    nc = Ac.shape[0]
    Acl = np.zeros((n + nc, n + nc))
    Acl[:n, :n] = Ad + Bu @ Dc @ Cy
    Acl[:n, n:] = Bu @ Cc
    Acl[n:, :n] = Bc @ Cy
    Acl[n:, n:] = Ac
    return Acl


def closed_loop_eigenvalues_s(ctrl, plant: LinearPlant, sample_time: float = 1e-3
                              ) -> np.ndarray:
    """Closed-loop eigenvalues (1/s, s-plane) of ``ctrl`` on ``plant`` (see
    :func:`closed_loop_matrix`)."""
    z = np.linalg.eigvals(closed_loop_matrix(ctrl, plant, sample_time)).astype(complex)
    return np.log(z) / sample_time


def closed_loop_max_re(ctrl, model: SymbolicModel, params: BrakeParams,
                       v_kmh: Sequence[float] = (5, 10, 15, 20, 25, 30, 40, 50, 60, 70),
                       mu_level: str = "mean", sample_time: float = 1e-3) -> dict[str, Any]:
    """Closed-loop max Re(lambda) (1/s) of ``ctrl`` on ``model`` along mu(v).

    The plant is linearised at each speed on the fit level ``mu_level`` (the friction
    law of ``params`` kept: the linear law takes mu and k_mu from the fit there; on the
    frame the steady state is continued from the previous speed, so give the speeds in
    order, lowest first, where friction selects the outward-endpiece branch) and
    closed with :func:`closed_loop_matrix` (zero-order hold, eigenvalues mapped to the
    s-plane by log z / T).
    """
    out_v, out_re, out_ol = [], [], []
    frame = model.info.get("family") == "frame"
    x_prev = None
    for vk in v_kmh:
        pk = params_at_speed(params, kmh_to_ms(vk), mu_level)
        if pk.friction_law == "fit":
            pk = pk.replace(v_eps=max(pk.v_eps, 0.05))
        # frame: continuation along the speed (one branch of the contact steady states)
        lp = linear_plant(model, pk, x0=x_prev)
        if frame:
            x_prev = lp.op.x
        out_v.append(float(vk))
        out_re.append(float(closed_loop_eigenvalues_s(ctrl, lp, sample_time).real.max()))
        out_ol.append(float(np.linalg.eigvals(np.asarray(lp.sys.A)).real.max()))
    re = np.array(out_re)
    return {"v_kmh": out_v, "max_re": out_re, "open_loop_max_re": out_ol,
            "max_re_overall": float(re.max()),
            "unstable_v_kmh": [v for v, r in zip(out_v, out_re) if r > 0]}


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
    :func:`plant.frame.analysis.frame_steady_state`) and closed with ``ctrl`` as in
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


# --- nonlinear runs --------------------------------------------------------------------

@dataclass
class EvalRun:
    """One evaluated run and its baseline.

    Attributes
    ----------
    controller, scenario, model : str
        Names.
    metrics, baseline : dict
        Metric sets (plant/metrics.py) of the controlled and the uncontrolled run.
    sim, sim_baseline : SimResult
        The simulations.
    info : dict
        Steady values, design metadata, closed-loop max Re over speed.
    """

    controller: str
    scenario: str
    model: str
    metrics: dict[str, float]
    baseline: dict[str, float]
    sim: SimResult
    sim_baseline: SimResult
    info: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """JSON of ``mtbctl evaluate`` for this run."""
        return {"controller": self.controller, "scenario": self.scenario,
                "model": self.model, "metrics": self.metrics, "baseline": self.baseline,
                "info": self.info}


_BASELINES: dict[tuple, Any] = {}
"""Uncontrolled reference runs by (model, params, scenario, sample time, speed range)."""


@lru_cache(maxsize=16)
def _limit_cycle_state(model: SymbolicModel, params: BrakeParams, t_pre: float = 10.0):
    lp = linear_plant(model, params)
    x0 = lp.op.x.copy()
    _kick(model, x0, 2e-3)
    sim = Simulator(model, params, inputs=dict(zip(model.input_names, lp.op.u, strict=True)))
    res = sim.run(t_pre, x0, dt_out=1e-3)
    return res.x[-1].copy()


def _steady_eq(model, p, sc: Scenario, res: SimResult, lp: LinearPlant) -> float:
    """Equivalent brake force (1.19) of the vibration-free steady states along the run
    (constant speed: the steady F_B; braking: steady F_B(v) at 8 speeds, interpolated
    along v(t))."""
    if sc.kind != "braking":
        return float(lp.op.outputs["F_B"])
    key = ("steady", model.name, p, sc.name)
    if key not in _BASELINES:
        v_grid = np.linspace(kmh_to_ms(sc.v_end_kmh), kmh_to_ms(sc.v0_kmh), 8)
        F, x_prev = [], None
        for v in v_grid:
            lp_v = linear_plant(model, p.replace(v=float(v)), x0=x_prev)
            F.append(lp_v.op.outputs["F_B"])
            if model.info.get("family") == "frame":
                x_prev = lp_v.op.x
        v_t = np.asarray(res.params["v"])
        F_t = np.interp(v_t, v_grid, F)
        _BASELINES[key] = float(np.trapezoid(F_t * v_t, res.t) / np.trapezoid(v_t, res.t))
    return _BASELINES[key]


def default_preset_name(model_name: str) -> str:
    """Default preset of a model in the harness: thesis-ch5-frame (four-magnet),
    thesis-ch5-lever4 (four-magnet-lever*), thesis-ch4 (chapter-3 models)."""
    if model_name in FRAME_MODELS:
        return "thesis-ch5-frame"
    return "thesis-ch5-lever4" if _structural(model_name) else "thesis-ch4"


def default_params(model_name: str) -> BrakeParams:
    """Default base parameters of a model in the harness (:func:`default_preset_name`)."""
    return preset(default_preset_name(model_name))


def _stop_threshold(model_name: str, lp: LinearPlant) -> float | np.ndarray:
    """Force below which a stop counts as open (plant.metrics.run_metrics)."""
    if model_name not in FRAME_MODELS:
        return 0.0
    return 0.01 * np.array([lp.op.outputs[f"F_B_{s}"] for s in ("A", "C")])


def _run_plant(model: SymbolicModel, p: BrakeParams) -> LinearPlant:
    """Initial steady state of a run. Frame: continued in the speed from 20 km/h (the
    design speed, where friction selects the outward-endpiece contact branch) to the
    run's speed; above ~30 km/h at e_z = 0.8 mm the plain solve from rest lands on the
    statically unstable inward-endpiece branch (real eigenvalue +30 1/s at 43.2 km/h)."""
    if model.info.get("family") != "frame" or abs(p.v - kmh_to_ms(20.0)) < 1e-9:
        return linear_plant(model, p)
    x = None
    for v in np.linspace(kmh_to_ms(20.0), p.v, 1 + int(np.ceil(abs(p.v * 3.6 - 20) / 5))):
        lp = linear_plant(model, p.replace(v=float(v)), x0=x)
        x = lp.op.x
    return lp


def _kick(model: SymbolicModel, x: np.ndarray, kick: float) -> None:
    ms = model.magnet_states or ((0,),)
    for j, states in enumerate(ms):
        x[states[0]] += kick * (1 if j % 2 == 0 else -1)


def _simulate(model, p_run, sc: Scenario, ctrl, x0, u_op):
    Ts = ctrl.sample_time or 1e-3
    if sc.kind == "braking":
        v0 = kmh_to_ms(sc.v0_kmh)
        t_end = (v0 - kmh_to_ms(sc.v_end_kmh)) / sc.decel
        sched = {"v": ramp_to_zero(v0, sc.decel)}
    else:
        t_end, sched = sc.t_end, None
    frame = model.info.get("family") == "frame"
    # frame: the manoeuvre's tolerances (plant/frame/manoeuvre.py; contact forces ~1e4 N)
    rtol, atol = (1e-6, 1e-9) if frame else (1e-7, 1e-10)
    sim = Simulator(model, p_run, inputs=dict(zip(model.input_names, u_op, strict=True)),
                    param_schedules=sched, rtol=rtol, atol=atol)
    return sim.run(t_end, x0, dt_out=Ts, controller=ctrl), t_end


def evaluate(
    controller: str,
    scenario: str = "nominal",
    model_name: str = "single",
    params: BrakeParams | None = None,
    *,
    sample_time: float = 1e-3,
    noise: bool = True,
    seed: int = 0,
    speed_range: bool = True,
    loop_sources: bool = False,
) -> EvalRun:
    """Run ``controller`` (or a passive design) on ``scenario`` with its baseline.

    Parameters
    ----------
    controller : str
        Name from :data:`CONTROLLERS` or :data:`PASSIVE`.
    scenario : str
        Name from :data:`SCENARIOS`.
    model_name : str
        Registered base model (single, double-series, double-parallel, four-magnet-lever,
        four-magnet ...).
    params : BrakeParams, optional
        Base parameters (default preset thesis-ch4; thesis-ch5-lever4 on the
        four-magnet lever models, thesis-ch5-frame on ``four-magnet``).
    sample_time : float
        Controller sample time (s).
    noise : bool
        Seeded sensor noise on every measurement (plant/sensors.py defaults).
    seed : int
        Noise seed.
    speed_range : bool
        Also compute the closed-loop max Re(lambda) over 5-70 km/h (mean mu).
    loop_sources : bool
        ``four-magnet`` only: one DC converter per electrical loop (actuation
        ``both-individual-per-loop``: inputs ``u_cmd_<loop>``, e.g. ``u_cmd_AB``,
        ``u_cmd_CD`` with ``design-d3``), so voltage controllers act on each loop; the
        uncontrolled reference stays the original design with one common source.
    """
    sc = scenario_by_name(scenario)
    check_scenario_model(sc, model_name)
    base = params or default_params(model_name)
    passive_name, active_name = split_combination(controller)
    passive = passive_name is not None
    design = "original"
    p_base = base
    if passive and active_name is not None and not _structural(model_name):
        raise ModelError(f"combinations {controller!r} (passive + active) need a "
                         f"structural design variant (four-magnet models), not {model_name!r}")
    if passive and _structural(model_name):
        design = passive_name[7:]
    elif passive:
        if controller == "design-d3":
            raise ModelError("design-d3 (lengthwise series pairs) exists only for the "
                             f"four-magnet models, not for {model_name!r}")
        p_base = apply_lever_design(design_by_name(controller[7:]), base)
    # The uncontrolled reference is always the original design.
    p_run_ref = scenario_params(base, sc)
    p_run = scenario_params(p_base, sc)
    model = build_plant(model_name, p_run, _actuation(model_name, loop_sources), design)
    model_ref = build_plant(model_name, p_run_ref, _actuation(model_name))
    ctrl_name = active_name or "none"
    ctrl, lp, _ = design_controller(ctrl_name, model_name, p_base, sc, sample_time, design,
                                    loop_sources)
    if noise and ctrl.measurements:
        ctrl = MeasuredController(ctrl, seed=seed)
    lp_run = _run_plant(model, p_run)
    lp_ref = _run_plant(model_ref, p_run_ref)
    ref = design_none(lp_ref, sample_time)

    def x_start(p, lp_):
        if sc.start == "limit_cycle":
            return _limit_cycle_state(lp_.model, p)
        x = lp_.op.x.copy()
        if sc.start == "mode":
            from plant.frame.analysis import mode_nudge

            return x + mode_nudge(lp_.model, lp_.op, "asym2", sc.kick)
        _kick(lp_.model, x, sc.kick)
        return x

    x0 = x_start(p_run, lp_run)
    res, _ = _simulate(model, p_run, sc, ctrl, x0, lp_run.op.u)
    lims = lp.limits()
    n_mag = max(1, len(model.magnet_names))
    kw = {"u_limits": lims, "n_magnets": n_mag,
          "contact_threshold": _stop_threshold(model_name, lp_ref)}
    v_c = None if sc.kind == "braking" else p_run.v
    m = run_metrics(res, sc.eval_from, v=v_c, u_nominal=lp_run.op.u, **kw)
    full = run_metrics(res, 0.0, v=v_c, u_nominal=lp_run.op.u, **kw)
    m.update({k: full[k] for k in ACTUATOR_KEYS})
    key = (model_name, base, sc.name, sample_time, speed_range)
    if key not in _BASELINES:
        # The uncontrolled reference (original design) is the same for every controller.
        x0_ref = x_start(p_run_ref, lp_ref)
        res_ref, _ = _simulate(model_ref, p_run_ref, sc, ref, x0_ref, lp_ref.op.u)
        v_r = None if sc.kind == "braking" else p_run_ref.v
        # the reference's own input limits (its inputs differ with loop_sources)
        kw_ref = {**kw, "u_limits": input_limits(model_ref)}
        b = run_metrics(res_ref, sc.eval_from, v=v_r, u_nominal=lp_ref.op.u, **kw_ref)
        full = run_metrics(res_ref, 0.0, v=v_r, u_nominal=lp_ref.op.u, **kw_ref)
        b.update({k: full[k] for k in ACTUATOR_KEYS})
        if speed_range:
            b["closed_loop_max_re"] = closed_loop_max_re(
                ref, model_ref, _ez(base, sc), sample_time=sample_time)["max_re_overall"]
        if len(_BASELINES) > 32:
            _BASELINES.clear()
        _BASELINES[key] = (res_ref, b)
    res_ref, b = _BASELINES[key]
    b = dict(b)
    info: dict[str, Any] = {
        "F_B_steady": _steady_eq(model_ref, p_run_ref, sc, res_ref, lp_ref),
        "scenario_description": sc.description,
        "design_point": design_params(p_base, sc).v * 3.6,
        "sample_time": sample_time, "noise": noise, "seed": seed,
    }
    if loop_sources:
        info["loop_sources"] = True
    if speed_range:
        inner = ctrl.controller if isinstance(ctrl, MeasuredController) else ctrl
        try:
            cl = closed_loop_max_re(inner, model, _ez(p_base if passive else base, sc),
                                    sample_time=sample_time)
        except (DesignError, ModelError) as exc:  # pragma: no cover - reported, not fatal
            cl = {"error": str(exc), "max_re_overall": float("nan")}
        m["closed_loop_max_re"] = cl["max_re_overall"]
        info["speed_range"] = cl
    return EvalRun(controller, sc.name, model_name, m, b, res, res_ref, info)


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
    raise ModelError(
        f"controller {controller!r} is unknown; expected one of "
        f"{', '.join([*CONTROLLERS, *PASSIVE])} or DESIGN+CONTROLLER "
        "(e.g. design-d3+lqr-voltage on the four-magnet models)"
    )


def _ez(params: BrakeParams, sc: Scenario) -> BrakeParams:
    """``params`` at the scenario's e_z (the plant of the speed-range analysis)."""
    return params if sc.e_z is None else params.replace(e_z=float(sc.e_z))


def evaluate_many(controllers: Sequence[str], scenarios: Sequence[str],
                  model_name: str = "single", params: BrakeParams | None = None,
                  progress: bool = False, **kw) -> list[EvalRun]:
    """:func:`evaluate` over every (controller, scenario) pair, with a progress bar."""
    from tqdm import tqdm

    pairs = [(c, s) for s in scenarios for c in controllers]
    for s in scenarios:
        scenario_by_name(s)
    out = []
    for c, s in tqdm(pairs, desc=f"evaluate {model_name}", disable=not progress):
        out.append(evaluate(c, s, model_name, params, **kw))
    return out


def metrics_table(runs: Sequence[EvalRun], keys: Sequence[str] | None = None
                  ) -> list[dict[str, Any]]:
    """Rows (dicts) of the evaluation table: controller, scenario, selected metrics and
    the baseline's F_B_vib_rms and F_B_eq."""
    keys = keys or ("F_B_vib_rms", "F_B_vib_pp", "F_B_eq", "stop_contact_lost_s",
                    "stopping_distance_m", "u_min", "u_max", "du_rms", "dp_rms_bar",
                    "saturated_s", "alpha_amp", "closed_loop_max_re")
    rows = []
    for r in runs:
        row: dict[str, Any] = {"model": r.model, "scenario": r.scenario,
                               "controller": r.controller}
        row.update({k: r.metrics.get(k) for k in keys})
        row["baseline_F_B_vib_rms"] = r.baseline["F_B_vib_rms"]
        row["baseline_F_B_eq"] = r.baseline["F_B_eq"]
        row["F_B_steady"] = r.info["F_B_steady"]
        rows.append(row)
    return rows

