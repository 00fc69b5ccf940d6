"""The registered environment ids (gymnasium ``mtb`` namespace) and their arguments.

Versions (like gymnasium's own: a new version whenever the observations, reward or
dynamics of an id change):

- ``-v0``: the first environments: common voltage or common pressure, the one-sided
  brake-force deficit reward (``reward="deficit"``) and the ``legacy`` measurement set
  (total F_B, loop currents, strain gauges, actuator output), noise-free, a fixed speed
  (7.2 km/h, Table 4.1) or a 43.2 km/h stop. Kept unchanged for the policies trained on
  them.
- ``-v1``: the actuations of the evaluation harness (per-magnet/per-corner cylinders,
  one converter per electrical loop, both), the braking-force contract reward
  (:mod:`envs.reward`), realistic sensors (per-magnet stop forces, loop currents,
  strain gauges, accelerometers, actuator outputs, with the noise levels of
  :data:`plant.sensors.DEFAULT_NOISE`) and scenarios a brake sees: constant-speed
  windows at a speed drawn per episode from 5-25 km/h, or a stop from 43.2 km/h at
  1.6 m/s² (7.5 s, thesis Fig. 5.5), each with the friction level (Table 2.2 low / mean
  / high) drawn per episode; presets ``thesis-ch5`` (single, double) and
  ``thesis-ch5-lever4`` (four-magnet lever); the flexible frame ``Frame*``
  (``four-magnet``, preset ``thesis-ch5-frame``): 20 km/h windows of 0.5 s or the
  43.2 km/h stop, mean or high friction and e_z drawn from 0-1 mm per episode.
"""

from __future__ import annotations

from typing import Any

from plant.models import MODEL_NAMES

__all__ = ["ENV_TABLE", "FRAME_BRAKING", "FRAME_CONSTANT", "FRAME_IDS", "V1_BRAKING",
           "V1_CONSTANT"]

_LEGACY = {"reward": "deficit", "observe": "legacy"}

V1_CONSTANT: dict[str, Any] = {
    "scenario": "constant", "speed_kmh": 15.0, "speed_range_kmh": (5.0, 25.0),
    "mu_levels": ("low", "mean", "high"), "sensor_noise": 1.0, "episode_time": 1.0,
}
"""Scenario arguments of the constant-speed ``-v1`` ids (the limit cycle the episodes
start on is the one at 15 km/h, the middle of the speed range)."""

V1_BRAKING: dict[str, Any] = {
    "scenario": "braking", "braking_start_kmh": 43.2, "deceleration": 1.6,
    "mu_levels": ("low", "mean", "high"), "sensor_noise": 1.0,
}
"""Scenario arguments of the braking ``-v1`` ids."""

FRAME_CONSTANT: dict[str, Any] = {
    "scenario": "constant", "speed_kmh": 20.0, "mu_levels": ("mean", "high"),
    "randomize": (("e_z", 0.0, 1.0e-3),), "sensor_noise": 1.0, "episode_time": 0.5,
}
"""Scenario arguments of the constant-speed frame ids: 20 km/h (the design speed of the
harness' frame controllers), mean or high mu and the pick-up welding offset e_z drawn
from 0-1 mm per episode, 0.5 s from the steady state plus an asym2 nudge."""

FRAME_BRAKING: dict[str, Any] = {
    "scenario": "braking", "braking_start_kmh": 43.2, "deceleration": 1.6,
    "mu_levels": ("mean", "high"), "randomize": (("e_z", 0.0, 1.0e-3),),
    "sensor_noise": 1.0,
}
"""Scenario arguments of the braking frame ids (43.2 km/h to standstill, thesis
Fig. 5.5)."""

_V1_PRESETS: dict[str, str] = {
    "single": "thesis-ch5", "double-series": "thesis-ch5", "double-parallel": "thesis-ch5",
    "four-magnet-lever": "thesis-ch5-lever4", "four-magnet": "thesis-ch5-frame",
}
"""The preset of the ``-v1`` ids of each model."""

# (name stem, model, actuator, design) of the -v1 ids; the flexible frame (four-magnet,
# stepped by the implicit batched step) has the scenarios FRAME_CONSTANT / FRAME_BRAKING,
# the others V1_CONSTANT / V1_BRAKING
_V1: tuple[tuple[str, str, str, str], ...] = (
    ("SingleVoltage", "single", "voltage", "original"),
    ("SinglePressure", "single", "pressure", "original"),
    ("SingleBoth", "single", "both", "original"),
    ("DoubleSeriesPressure2", "double-series", "pressure-individual", "original"),
    ("DoubleSeriesBoth2", "double-series", "both-individual", "original"),
    ("DoubleParallelVoltage2", "double-parallel", "voltage-per-loop", "original"),
    ("DoubleParallelPressure2", "double-parallel", "pressure-individual", "original"),
    ("DoubleParallelBoth2", "double-parallel", "both-individual-per-loop", "original"),
    ("FourLeverPressure4", "four-magnet-lever", "pressure-individual", "original"),
    ("FourLeverVoltage2", "four-magnet-lever", "voltage-per-loop", "original"),
    ("FourLeverD3Voltage2", "four-magnet-lever", "voltage-per-loop", "d3"),
    ("FourLeverBoth", "four-magnet-lever", "both-individual-per-loop", "original"),
    ("FourLeverD3Both", "four-magnet-lever", "both-individual-per-loop", "d3"),
    ("FramePressure4", "four-magnet", "pressure-individual", "original"),
    ("FrameVoltage2", "four-magnet", "voltage-per-loop", "original"),
    ("FrameD3Voltage2", "four-magnet", "voltage-per-loop", "d3"),
)


def _table() -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {"mtb/TrackBrake-v0": dict(_LEGACY)}
    for mname, model in (("Single", "single"), ("Double", "double-series"),
                         ("Four", "four-magnet-lever")):
        if model not in MODEL_NAMES:
            continue
        for aname, act in (("Voltage", "voltage"), ("Pressure", "pressure")):
            out[f"mtb/{mname}{aname}-v0"] = {"model": model, "actuator": act, **_LEGACY}
    out["mtb/SingleVoltageBraking-v0"] = {"model": "single", "actuator": "voltage",
                                          "scenario": "braking", **_LEGACY}
    out["mtb/TrackBrake-v1"] = {}
    for stem, model, act, design in _V1:
        if model not in MODEL_NAMES:
            continue
        base = {"model": model, "actuator": act, "preset": _V1_PRESETS[model]}
        if design != "original":
            base["design"] = design
        frame = model == "four-magnet"
        out[f"mtb/{stem}-v1"] = {**base, **(FRAME_CONSTANT if frame else V1_CONSTANT)}
        out[f"mtb/{stem}Braking-v1"] = {**base, **(FRAME_BRAKING if frame else V1_BRAKING)}
    return out


ENV_TABLE: dict[str, dict[str, Any]] = _table()
"""Registered ids and their keyword arguments."""

FRAME_IDS: tuple[str, ...] = tuple(k for k, v in ENV_TABLE.items()
                                   if v.get("model") == "four-magnet")
"""The registered flexible-frame ids (their setup solves the frame: seconds each)."""
