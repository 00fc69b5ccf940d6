"""Time-domain study analyses: ``braking`` (with its named scenarios) and ``limit_cycle``.

``braking`` simulates a braking manoeuvre (:func:`plant.scenarios.run_braking`: speed
falling to standstill, friction fit (2.3) at the point's ``mu_level``, brake on at
``t_on``, off below ``v_off``) for the point's model, design and parameters, and returns
the shared metric set of :func:`plant.scenarios.braking_metrics` (F_B vibration RMS and
peak-to-peak, lost stop contact time, equivalent brake force (1.19), stopping distance,
source energy, u RMS, max |alpha|) plus a decimated time history of F_B and the speed
for the report.

``limit_cycle`` simulates from rest with the voltage step of Fig. 4.5 and converges the
periodic orbit by shooting (:func:`plant.limit_cycle.find_limit_cycle`): frequency,
Floquet stability, amplitude and mean of chosen signals, and the mean brake force on
the cycle relative to the steady one (DESIGN.md §7: about a quarter lower on the
Table 4.1 cycle). A point without a limit cycle (the steady state is stable) is stored
as failed with the reason.

Scenarios are named here (:data:`SCENARIO_SPECS`, fields of
:class:`plant.scenarios.BrakingScenario` in km/h at the edge); a study lists them in
``study.scenarios``. The point's ``mu_level`` (grid axis or preset) sets the friction
level of the manoeuvre.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from mtbctl.study.analyses import PointContext, register_analysis, register_scenario
from plant.errors import ModelError
from plant.limit_cycle import find_limit_cycle
from plant.scenarios import BrakingScenario, run_braking
from plant.units import kmh_to_ms

__all__ = ["SCENARIO_SPECS", "braking_scenario"]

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


def braking_scenario(name: str, mu_level: str, dt_out: float) -> BrakingScenario:
    """The :class:`BrakingScenario` of a named scenario at a friction level."""
    if name not in SCENARIO_SPECS:
        raise ModelError(f"scenario {name!r} is unknown; expected one of "
                         f"{', '.join(SCENARIO_SPECS)}")
    s = SCENARIO_SPECS[name]
    return BrakingScenario(v0=kmh_to_ms(s["v0_kmh"]), decel=s["decel"],
                           v_off=kmh_to_ms(s["v_off_kmh"]), mu_level=mu_level,
                           dt_out=dt_out)


def _braking(ctx: PointContext, options: Mapping[str, Any]) -> dict[str, Any]:
    if ctx.controller != "passive":
        raise ModelError(f"controller {ctx.controller!r} is not available to the braking "
                         "analysis yet (only 'passive')")
    sc = braking_scenario(ctx.scenario, ctx.params.mu_level, float(options["dt_out"]))
    res = run_braking(ctx.model_name, ctx.params, sc, design=ctx.design)
    out: dict[str, Any] = {f"braking.{k}": float(v) for k, v in res.metrics.items()}
    n = int(options["history_points"])
    if n > 0:
        t = res.sim.t
        idx = np.unique(np.linspace(0, t.size - 1, min(n, t.size)).round().astype(int))
        out["braking.history.t"] = t[idx]
        out["braking.history.F_B"] = np.asarray(res.sim["F_B"])[idx]
        out["braking.history.v_kmh"] = np.asarray(res.sim.params["v"])[idx] * 3.6
    return out


register_analysis(
    "braking", _braking,
    "braking manoeuvre (scenario) simulated: F_B vibration RMS / peak-to-peak, lost stop "
    "contact, F_B,eq (1.19), stopping distance, energy; decimated F_B(t)",
    options={"dt_out": 2e-3, "history_points": 400}, needs=("scenario",),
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
