"""Gymnasium environments of the magnetic track brake (registered in the ``mtb`` namespace).

Importing :mod:`envs` registers the ids of :data:`envs.ids.ENV_TABLE` (the table
with model, actuators, observation, reward and episode of each is in docs/envs.md):

- ``mtb/TrackBrake-v1``: the general env, keyword arguments ``model``, ``actuator``,
  ``scenario`` and more (see :class:`envs.track_brake.TrackBrakeEnv`); ``-v0`` the same
  with the v0 reward and measurements;
- ``-v1`` presets for every actuation of the evaluation harness: ``Single{Voltage,
  Pressure,Both}``, ``DoubleSeries{Pressure2,Both2}``, ``DoubleParallel{Voltage2,
  Pressure2,Both2}``, ``FourLever{Pressure4,Voltage2,D3Voltage2,Both,D3Both}``, each
  as constant-speed windows and as ``...Braking`` (43.2 km/h to standstill);
- the ``-v0`` presets ``{Single,Double,Four}{Voltage,Pressure}`` and
  ``SingleVoltageBraking`` (common command only), kept for the policies trained on them.

Each id also has a ``vector_entry_point`` (:func:`envs.vector.make_vector_env`), so
``gymnasium.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` steps
the N plants in one compiled call.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from envs.config import EnvConfig
from envs.ids import ENV_TABLE
from envs.track_brake import TrackBrakeEnv
from envs.vector import (
    BatchedTrackBrake,
    TrackBrakeVectorEnv,
    make_sb3_vec_env,
    make_vector_env,
)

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

PRESET_KWARGS: dict[str, dict] = ENV_TABLE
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
            max_episode_steps=EnvConfig.from_kwargs(kwargs).n_steps,
            kwargs=dict(kwargs),
        )


register_envs()
