"""Gymnasium environments of the magnetic track brake (registered in the ``mtb`` namespace).

Importing :mod:`envs` registers

- ``mtb/TrackBrake-v0``: the general env, keyword arguments ``model``, ``actuator``,
  ``scenario`` and more (see :class:`envs.track_brake.TrackBrakeEnv`);
- presets ``mtb/{Single,Double,Four}{Voltage,Pressure}-v0`` (constant speed, start on
  the limit cycle; ``Double`` is the series-wired double magnet, ``Four`` the
  ``four-magnet-lever`` model and only registered when that model exists) and
  ``mtb/SingleVoltageBraking-v0`` (43.2 km/h to standstill).

Each id also has a ``vector_entry_point`` (:func:`envs.vector.make_vector_env`), so
``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` steps
the N plants in one compiled call.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from envs.config import EnvConfig
from envs.track_brake import TrackBrakeEnv
from envs.vector import (
    BatchedTrackBrake,
    TrackBrakeVectorEnv,
    make_sb3_vec_env,
    make_vector_env,
)
from plant.models import MODEL_NAMES

__all__ = [
    "ENV_IDS",
    "PRESET_KWARGS",
    "BatchedTrackBrake",
    "EnvConfig",
    "TrackBrakeEnv",
    "TrackBrakeVectorEnv",
    "make_sb3_vec_env",
    "make_vector_env",
    "register_envs",
]

_MODELS = {"Single": "single", "Double": "double-series", "Four": "four-magnet-lever"}
_ACTUATORS = {"Voltage": "voltage", "Pressure": "pressure"}


def _preset_kwargs() -> dict[str, dict]:
    out: dict[str, dict] = {"mtb/TrackBrake-v0": {}}
    for mname, model in _MODELS.items():
        if model not in MODEL_NAMES:
            continue
        for aname, act in _ACTUATORS.items():
            out[f"mtb/{mname}{aname}-v0"] = {"model": model, "actuator": act}
    out["mtb/SingleVoltageBraking-v0"] = {"model": "single", "actuator": "voltage",
                                          "scenario": "braking"}
    return out


PRESET_KWARGS: dict[str, dict] = _preset_kwargs()
"""Registered ids and their keyword arguments."""

ENV_IDS: tuple[str, ...] = tuple(PRESET_KWARGS)
"""Every registered id."""


def register_envs() -> None:
    """Register the ids (idempotent; called on import)."""
    for env_id, kwargs in PRESET_KWARGS.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point="envs.track_brake:TrackBrakeEnv",
            vector_entry_point="envs.vector:make_vector_env",
            max_episode_steps=EnvConfig(**kwargs).n_steps,
            kwargs=dict(kwargs),
        )


register_envs()
