"""Time-domain study analyses: ``braking`` (with its named scenarios) and ``limit_cycle``.

``braking`` simulates a braking manoeuvre (:func:`plant.scenarios.run_braking`: speed
falling to standstill, friction fit (2.3) at the point's ``mu_level``, brake on at
``t_on``, off below ``v_off``) for the point's model, design and parameters, and returns
the suite's one metric set :func:`plant.metrics.run_metrics` over the time the brake is
applied (F_B vibration RMS and peak-to-peak, lost stop contact time, equivalent brake
force (1.19), stopping distance, actuator effort, source energy, max |alpha|) plus a
decimated time history of F_B and the speed for the report.

``limit_cycle`` simulates from rest with the voltage step of Fig. 4.5 and converges the
periodic orbit by shooting (:func:`plant.limit_cycle.find_limit_cycle`): frequency,
Floquet stability, amplitude and mean of chosen signals, and the mean brake force on
the cycle relative to the steady one (docs/model_notes.md: about a quarter lower on the
Table 4.1 cycle). A point without a limit cycle (the steady state is stable) is stored
as failed with the reason.

Controllers: every controller of the control harness
(:data:`controllers.catalogue.CONTROLLERS`, e.g. ``lqr-voltage``, ``lqg-voltage``,
``scheduled-both``; not its ``none``, which is ``passive`` here) is a valid study
controller. A controlled point designs the controller exactly as the harness does for
its braking scenarios (fixed gains at 20 km/h on mean mu, scheduled ones along mean
mu(v), 1 ms sample time, ideal measurements) and simulates the harness' actuated model
(voltage supply + cylinder(s), plant/actuators.py) through the same manoeuvre as the
passive points: cylinder(s) at their nominal pressure, supply off until ``t_on``, then
the controller (switched on at ``t_on``) commands the inputs. The metrics are those of
the passive points, so both are compared directly.

Scenarios are named here (:data:`SCENARIO_SPECS`, fields of
:class:`plant.scenarios.Scenario`, the suite's one scenario type, in km/h at the edge);
a study lists them in ``study.scenarios``. The point's ``mu_level`` (grid axis or
preset) sets the friction level of the manoeuvre.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from controllers.catalogue import CONTROLLERS as HARNESS_CONTROLLERS
from mtbctl.study.registry import (
    PointContext,
    register_analysis,
    register_controller,
    register_scenario,
)
from plant.errors import ModelError, unknown_choice
from plant.limit_cycle import find_limit_cycle
from plant.scenarios import Scenario, run_braking
from plant.units import kmh_to_ms, ms_to_kmh

__all__ = ["SCENARIO_SPECS", "SwitchedOn", "braking_scenario", "controlled_braking"]

SCENARIO_SPECS: dict[str, dict[str, Any]] = {
    "stop_60": {"v0_kmh": 60.0, "decel": 1.0, "v_off_kmh": 10.0,
                "doc": "60 km/h to standstill at 1 m/s^2, brake released below 10 km/h"},
    "stop_43": {"v0_kmh": 43.2, "decel": 1.0, "v_off_kmh": 10.0,
                "doc": "43.2 km/h (thesis 5.4) at 1 m/s^2, released below 10 km/h"},
    "short_43": {"v0_kmh": 43.2, "decel": 2.0, "v_off_kmh": 10.0,
                 "doc": "43.2 km/h at 2 m/s^2, released below 10 km/h (quick)"},
}
"""Named braking scenarios (speeds in km/h)."""

for _name, _spec in SCENARIO_SPECS.items():
    register_scenario(_name, _spec["doc"])


for _name in HARNESS_CONTROLLERS:
    if _name != "none":
        register_controller(_name, "controller of the control harness "
                            "(controllers/evaluation.py), designed as for its braking runs")

DESIGN_V_KMH = 20.0
"""Design speed of fixed-gain controllers (as the harness' braking scenarios)."""
SAMPLE_TIME = 1e-3
"""Controller sample time (s)."""


class SwitchedOn:
    """A sampled controller that holds ``u_off`` before ``t_on`` and runs ``inner`` from
    then on (reset at the start of the run, first called at ``t_on``).

    Parameters
    ----------
    inner : Controller
        Sampled controller (plant/control_protocol.py).
    t_on : float
        Switch-on time (s).
    u_off : numpy.ndarray
        Model input before ``t_on``.
    """

    def __init__(self, inner, t_on: float, u_off: np.ndarray) -> None:
        self.inner = inner
        self.t_on = float(t_on)
        self.u_off = np.asarray(u_off, dtype=float)
        self.measurements = tuple(inner.measurements)
        self.sample_time = inner.sample_time
        self.name = getattr(inner, "name", "controller")

    def reset(self) -> None:
        """Reset the inner controller."""
        self.inner.reset()

    def __call__(self, t: float, y) -> np.ndarray:
        """Input at time ``t`` (s) for measurements ``y``."""
        if t < self.t_on - 1e-12:
            return self.u_off.copy()
        return np.asarray(self.inner(t, y), dtype=float)


def controlled_braking(name: str, model_name: str, params, sc: Scenario,
                       design: str = "original"):
    """Braking run of ``sc`` with harness controller ``name`` (see the module docstring).

    Returns
    -------
    plant.scenarios.BrakingResult
    """
    from controllers.catalogue import actuation_for, design_controller
    from controllers.linear_plant import build_plant
    from plant.scenarios import scenario_params

    design_sc = dataclasses.replace(sc, name=f"study-{name}", mu_level="mean",
                                    design_v=kmh_to_ms(DESIGN_V_KMH))
    ctrl, lp, _ = design_controller(name, model_name, params, design_sc, SAMPLE_TIME, design)
    model = build_plant(model_name, scenario_params(params, sc), actuation_for(model_name), design)
    if tuple(model.input_names) != tuple(lp.input_names):  # pragma: no cover - invariant
        raise ModelError(f"design plant inputs {lp.input_names} differ from the run's "
                         f"{model.input_names}")
    volt = [i for i, n in enumerate(model.input_names) if n.startswith("u_")]
    u_off = np.asarray(lp.op.u, dtype=float).copy()
    u_off[volt] = 0.0
    x0 = np.zeros(model.n_states)
    cyl = [i for i, n in enumerate(model.state_names) if n.startswith("p_cyl")]
    x0[cyl] = np.asarray(lp.op.x, dtype=float)[cyl]
    return run_braking(model, params, sc, controller=SwitchedOn(ctrl, sc.t_on, u_off),
                       design=design, x0=x0, u_nominal=np.asarray(lp.op.u, dtype=float))


def braking_scenario(name: str | None, mu_level: str, dt_out: float) -> Scenario:
    """The :class:`Scenario` of a named scenario at a friction level."""
    if name not in SCENARIO_SPECS:
        raise unknown_choice("scenario", name, SCENARIO_SPECS)
    s = SCENARIO_SPECS[name]
    return Scenario(v0=kmh_to_ms(s["v0_kmh"]), decel=s["decel"],
                           v_off=kmh_to_ms(s["v_off_kmh"]), mu_level=mu_level,
                           dt_out=dt_out)


def _braking(ctx: PointContext, options: Mapping[str, Any]) -> dict[str, Any]:
    sc = braking_scenario(ctx.scenario, ctx.params.mu_level, float(options["dt_out"]))
    if ctx.controller == "passive":
        res = run_braking(ctx.model_name, ctx.params, sc, design=ctx.design)
    else:
        res = controlled_braking(ctx.controller, ctx.model_name, ctx.params, sc, ctx.design)
    out: dict[str, Any] = {f"braking.{k}": float(v) for k, v in res.metrics.items()}
    n = int(options["history_points"])
    if n > 0:
        t = res.sim.t
        idx = np.unique(np.linspace(0, t.size - 1, min(n, t.size)).round().astype(int))
        out["braking.history.t"] = t[idx]
        out["braking.history.F_B"] = np.asarray(res.sim["F_B"])[idx]
        out["braking.history.v_kmh"] = ms_to_kmh(np.asarray(res.sim.params["v"])[idx])
    return out


register_analysis(
    "braking", _braking,
    "braking manoeuvre (scenario) simulated: F_B vibration RMS / peak-to-peak, lost stop "
    "contact, F_B,eq (1.19), stopping distance, energy; decimated F_B(t)",
    options={"dt_out": 2e-3, "history_points": 400}, needs=("scenario", "closed_loop"),
)


def _limit_cycle(ctx: PointContext, options: Mapping[str, Any]) -> dict[str, Any]:
    lc, _ = find_limit_cycle(ctx.model, ctx.params, t_end=float(options["t_end"]))
    amp, mean = lc.amplitude, lc.mean
    signals = list(options["signals"]) or ["F_B", lc.state_names[0]]
    out: dict[str, Any] = {
        "limit_cycle.frequency_hz": lc.frequency,
        "limit_cycle.period_s": lc.period,
        "limit_cycle.stable": float(lc.stable),
        "limit_cycle.max_floquet_abs": float(np.abs(lc.nontrivial_multipliers).max()),
    }
    for name in signals:
        out[f"limit_cycle.amplitude.{name}"] = float(amp[name])
        out[f"limit_cycle.mean.{name}"] = float(mean[name])
    steady = ctx.operating_point.outputs["F_B"]
    out["limit_cycle.F_B_mean_over_steady"] = float(mean["F_B"] / steady)
    return out


def _check_signals(model, options: Mapping[str, Any]) -> str | None:
    names = (*model.state_names, *model.output_names)
    unknown = [n for n in options.get("signals", []) if n not in names]
    if unknown:
        return (f"signal(s) {unknown} are not states or outputs of model {model.name!r}; "
                f"available: {', '.join(n for n in names if not n.startswith('P_'))}")
    return None


register_analysis(
    "limit_cycle", _limit_cycle,
    "periodic orbit from rest (voltage step at 0.3 s) by shooting: frequency, Floquet "
    "stability, amplitude/mean of signals, mean F_B over the steady F_B",
    options={"t_end": 10.0, "signals": []}, check=_check_signals,
)
