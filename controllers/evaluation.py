"""Evaluation harness: any controller or passive design on named scenarios.

Every run is a nonlinear closed-loop simulation (plant/simulate.py, zero-order hold at
the controller's sample time) of the actuated model (plant/actuators.py: the common
voltage supply AND one pneumatic cylinder per magnet on the single and double models),
so every controller acts on the same plant; inputs a controller does not use stay at
their nominal value. A common supply cannot reach the asymmetric mode of a double model,
so voltage-only designs there are rejected as not stabilisable. Measurements carry
seeded sensor noise (plant/sensors.py; ``noise=False`` for ideal measurements). Each
run is paired with the uncontrolled ``baseline`` (controller ``none``) from the same
initial state and evaluated with the metric set of plant/metrics.py (with the
braking-force contract: F_B_demand is the original design's vibration-free steady
brake force along the run, F_B_eq_ratio = F_B_eq / F_B_demand, du_mean / dp_mean_bar
the mean command deviations from nominal), plus the
closed-loop max Re(lambda) over the speed range (linear analysis of the same controller
on the plant linearised along mean mu(v) at 5-70 km/h).

Scenarios: controllers/scenarios.py; controllers and passive designs:
controllers/catalogue.py; the linear closed-loop analysis: controllers/closed_loop.py.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from controllers.baselines import design_none
from controllers.catalogue import (
    actuation_for,
    default_params,
    design_controller,
    is_structural,
    split_combination,
)
from controllers.closed_loop import closed_loop_max_re
from controllers.errors import DesignError
from controllers.linear_plant import LinearPlant, build_plant, linear_plant
from controllers.scenarios import (
    FRAME_MODELS,
    Scenario,
    check_scenario_model,
    design_params,
    scenario_by_name,
)
from plant.actuation import input_limits
from plant.designs import apply_lever_design, design_by_name
from plant.errors import ModelError, SteadyStateError, unknown_choice
from plant.metrics import run_metrics
from plant.model_info import is_frame
from plant.params import BrakeParams
from plant.progress import ProgressFn, report, scaled
from plant.scenarios import scenario_params
from plant.sensors import MeasuredController
from plant.simulate import SimResult, Simulator
from plant.symbolic import SymbolicModel
from plant.units import kmh_to_ms, ms_to_kmh

__all__ = [
    "ACTUATOR_KEYS",
    "INTEGRATORS",
    "EvalRun",
    "evaluate",
    "evaluate_many",
    "metrics_table",
]

ACTUATOR_KEYS = ("u_rms", "du_rms", "du_mean", "u_min", "u_max", "p_rms_bar", "dp_rms_bar",
                 "dp_mean_bar", "saturated_s")
"""Metrics evaluated over the whole run instead of the metric window."""

INTEGRATORS = ("auto", "cvodes", "trapezoidal")
"""Integrators of :func:`evaluate` (``auto``: trapezoidal on the frame, else CVODES)."""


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


def _frame_steady_forces(model, p: BrakeParams, v_grid: np.ndarray) -> list[float]:
    """Steady F_B of the frame at the speeds ``v_grid``, continued in the speed from
    20 km/h (where friction selects the outward-endpiece contact branch) up and down the
    grid; a step the solver cannot take is halved (at most 6 times), as the frame's speed
    sweeps do (a contact change lies between two grid speeds)."""
    v20 = kmh_to_ms(20.0)
    op20 = linear_plant(model, p.replace(v=v20)).op
    F = np.full(len(v_grid), np.nan)
    start = int(np.searchsorted(v_grid, v20))
    for order in (range(start, len(v_grid)), range(start - 1, -1, -1)):
        v_prev, x_prev, op = v20, op20.x, op20
        for k in order:
            target, depth = float(v_grid[k]), 0
            while v_prev != target:
                v = target if depth == 0 else v_prev + (target - v_prev) / 2 ** depth
                try:
                    op = linear_plant(model, p.replace(v=float(v)), x0=x_prev).op
                except SteadyStateError:
                    if depth >= 6:
                        raise
                    depth += 1
                    continue
                v_prev, x_prev, depth = v, op.x, 0
            F[k] = op.outputs["F_B"]
    return F.tolist()


def _steady_curve(model, p, sc: Scenario, lp: LinearPlant, v_t: np.ndarray | float):
    """The vibration-free steady brake force at the nominal inputs along the run (N):
    the steady F_B at constant speed, else steady F_B(v) at 8 speeds interpolated along
    v(t). It is the force the brake control unit demands (the braking-force contract)."""
    if sc.kind != "braking":
        return float(lp.op.outputs["F_B"])
    key = ("steady", model.name, p, sc.name)
    if key not in _BASELINES:
        v_grid = np.linspace(sc.v_end, sc.initial_speed(p), 8)
        if is_frame(model):
            F = _frame_steady_forces(model, p, v_grid)
        else:
            F = [linear_plant(model, p.replace(v=float(v))).op.outputs["F_B"]
                 for v in v_grid]
        _BASELINES[key] = (v_grid, np.asarray(F))
    v_grid, F = _BASELINES[key]
    return np.interp(np.asarray(v_t), v_grid, F)


def _steady_eq(model, p, sc: Scenario, res: SimResult, lp: LinearPlant) -> float:
    """Equivalent brake force (1.19) of the vibration-free steady states along the run
    (:func:`_steady_curve`)."""
    F_t = _steady_curve(model, p, sc, lp, res.params["v"] if sc.kind == "braking" else 0.0)
    if sc.kind != "braking":
        return float(F_t)
    v_t = np.asarray(res.params["v"])
    return float(np.trapezoid(F_t * v_t, res.t) / np.trapezoid(v_t, res.t))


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
    if not is_frame(model) or abs(p.v - kmh_to_ms(20.0)) < 1e-9:
        return linear_plant(model, p)
    x = None
    for v in np.linspace(kmh_to_ms(20.0), p.v, 1 + int(np.ceil(abs(ms_to_kmh(p.v) - 20) / 5))):
        lp = linear_plant(model, p.replace(v=float(v)), x0=x)
        x = lp.op.x
    return lp


def _kick(model: SymbolicModel, x: np.ndarray, kick: float) -> None:
    ms = model.magnet_states or ((0,),)
    for j, states in enumerate(ms):
        x[states[0]] += kick * (1 if j % 2 == 0 else -1)


def _simulate(model, p_run, sc: Scenario, ctrl, x0, u_op, progress=None,
              integrator: str = "cvodes"):
    Ts = ctrl.sample_time or 1e-3
    if sc.kind == "braking":
        t_end = sc.end_time()
        sched = {"v": sc.speed_profile()}
    else:
        t_end, sched = sc.end_time(), None
    frame = is_frame(model)
    # frame: the manoeuvre's tolerances (plant/frame/manoeuvre.py; contact forces ~1e4 N)
    rtol, atol = (1e-6, 1e-9) if frame else (1e-7, 1e-10)
    sim = Simulator(model, p_run, inputs=dict(zip(model.input_names, u_op, strict=True)),
                    param_schedules=sched, rtol=rtol, atol=atol, method=integrator)
    return sim.run(t_end, x0, dt_out=Ts, controller=ctrl, progress=progress), t_end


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
    progress: ProgressFn | None = None,
    integrator: str = "auto",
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
        One DC converter per electrical loop (models with more than one loop:
        :data:`controllers.catalogue.LOOP_SOURCE_MODELS`; actuation
        ``both-individual-per-loop``: inputs ``u_cmd_<loop>``, e.g. ``u_cmd_AB``,
        ``u_cmd_CD`` with ``design-d3``), so voltage controllers act on each loop; the
        uncontrolled reference stays the original design with one common source.
    progress : callable, optional
        ``progress(done, 1, label)`` (plant/progress.py) with the simulated share of the
        controlled run and of the baseline run.
    integrator : {"auto", "cvodes", "trapezoidal"}
        Integration of both runs (:class:`plant.simulate.Simulator` ``method``):
        ``trapezoidal`` = the fixed-step implicit scheme of plant/fixed_step.py (h =
        0.1 ms, the frame braking run's integrator), one controller sample at a time;
        ``auto`` (default) = ``trapezoidal`` on the flexible frame (``four-magnet``:
        10-20x faster than CVODES at equal accuracy, docs/frame.md, and what the frame
        table runs), CVODES on every other model.
    """
    if integrator not in INTEGRATORS:
        raise unknown_choice("integrator", integrator, INTEGRATORS)
    if integrator == "auto":
        integrator = "trapezoidal" if model_name in FRAME_MODELS else "cvodes"
    sc = scenario_by_name(scenario)
    check_scenario_model(sc, model_name)
    base = params or default_params(model_name)
    passive_name, active_name = split_combination(controller)
    passive = passive_name is not None
    design = "original"
    p_base = base
    if passive and active_name is not None and not is_structural(model_name):
        raise ModelError(f"combinations {controller!r} (passive + active) need a "
                         f"structural design variant (four-magnet models), not {model_name!r}")
    if passive_name is not None and is_structural(model_name):
        design = passive_name[7:]
    elif passive:
        if controller == "design-d3":
            raise ModelError("design-d3 (lengthwise series pairs) exists only for the "
                             f"four-magnet models, not for {model_name!r}")
        p_base = apply_lever_design(design_by_name(controller[7:]), base)
    # The uncontrolled reference is always the original design.
    p_run_ref = scenario_params(base, sc)
    p_run = scenario_params(p_base, sc)
    model = build_plant(model_name, p_run, actuation_for(model_name, loop_sources), design)
    model_ref = build_plant(model_name, p_run_ref, actuation_for(model_name))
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
            from plant.frame.linear_modes import mode_nudge

            return x + mode_nudge(lp_.model, lp_.op, "asym2", sc.kick)
        _kick(lp_.model, x, sc.kick)
        return x

    x0 = x_start(p_run, lp_run)
    res, _ = _simulate(model, p_run, sc, ctrl, x0, lp_run.op.u,
                       scaled(progress, 0.0, 0.45, 1.0, "controlled"), integrator)
    lims = lp.limits()
    n_mag = max(1, len(model.magnet_names))
    kw = {"u_limits": lims, "n_magnets": n_mag,
          "contact_threshold": _stop_threshold(model_name, lp_ref)}
    v_c = None if sc.kind == "braking" else p_run.v
    # the braking-force contract: the original design's steady force along the run
    demand = _steady_curve(model_ref, p_run_ref, sc, lp_ref,
                           res.params["v"] if sc.kind == "braking" else 0.0)
    kw["F_B_demand"] = demand
    m = run_metrics(res, sc.eval_from, v=v_c, u_nominal=lp_run.op.u, **kw)
    full = run_metrics(res, 0.0, v=v_c, u_nominal=lp_run.op.u, **kw)
    m.update({k: full[k] for k in ACTUATOR_KEYS})
    key = (model_name, base, sc.name, sample_time, speed_range, integrator)
    if key not in _BASELINES:
        # The uncontrolled reference (original design) is the same for every controller.
        x0_ref = x_start(p_run_ref, lp_ref)
        res_ref, _ = _simulate(model_ref, p_run_ref, sc, ref, x0_ref, lp_ref.op.u,
                               scaled(progress, 0.45, 0.45, 1.0, "uncontrolled"), integrator)
        v_r = None if sc.kind == "braking" else p_run_ref.v
        # the reference's own input limits (its inputs differ with loop_sources)
        kw_ref = {**kw, "u_limits": input_limits(model_ref),
                  "F_B_demand": _steady_curve(
                      model_ref, p_run_ref, sc, lp_ref,
                      res_ref.params["v"] if sc.kind == "braking" else 0.0)}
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
    report(progress, 0.9, 1.0, "closed-loop speed range")
    b = dict(b)
    info: dict[str, Any] = {
        "F_B_steady": _steady_eq(model_ref, p_run_ref, sc, res_ref, lp_ref),
        "scenario_description": sc.description,
        "design_point": ms_to_kmh(design_params(p_base, sc).v),
        "sample_time": sample_time, "noise": noise, "seed": seed, "integrator": integrator,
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


def _ez(params: BrakeParams, sc: Scenario) -> BrakeParams:
    """``params`` at the scenario's e_z (the plant of the speed-range analysis)."""
    return params if sc.e_z is None else params.replace(e_z=float(sc.e_z))


def evaluate_many(controllers: Sequence[str], scenarios: Sequence[str],
                  model_name: str = "single", params: BrakeParams | None = None,
                  progress: ProgressFn | None = None, **kw) -> list[EvalRun]:
    """:func:`evaluate` over every (controller, scenario) pair.

    ``progress(done, total, label)`` (plant/progress.py) counts runs; a run reports
    the simulated share of its scenario, so the ETA moves during long frame runs.
    """
    pairs = [(c, s) for s in scenarios for c in controllers]
    for s in scenarios:
        scenario_by_name(s)
    out = []
    for k, (c, s) in enumerate(pairs):
        sub = scaled(progress, k, 1.0, len(pairs), f"{c} on {s}")
        out.append(evaluate(c, s, model_name, params, progress=sub, **kw))
        report(progress, k + 1, len(pairs), f"{c} on {s}")
    return out


def metrics_table(runs: Sequence[EvalRun], keys: Sequence[str] | None = None
                  ) -> list[dict[str, Any]]:
    """Rows (dicts) of the evaluation table: controller, scenario, selected metrics and
    the baseline's F_B_vib_rms and F_B_eq."""
    keys = keys or ("F_B_vib_rms", "F_B_vib_pp", "F_B_eq", "F_B_eq_ratio",
                    "stop_contact_lost_s",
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
