"""RL policies as controllers of the plant's controller protocol.

:class:`PolicyController` runs an exported policy (:mod:`controllers.rl.export`) on raw
measurements, so the evaluation harness and the simulator treat it like any other
sampled controller (:mod:`plant.control_protocol`): ``measurements`` are the env's
measured signals, ``sample_time`` its control period, ``__call__(t, y)`` normalises
``y`` exactly like the env, runs the policy and returns the absolute model input
(the actuated model's inputs of :mod:`plant.actuators`: ``u_cmd`` in V, or
``u_src`` and ``p_cmd`` in Pa for the pressure actuator). The command is not clipped
here: the actuator model enforces its limits, exactly as in the env.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from controllers.rl.export import ExportedPolicy, load_policy
from envs.config import EnvConfig, PlantSetup, plant_setup
from plant.errors import ModelError

__all__ = ["PolicyController", "env_metadata", "load_policy_controller"]


def env_metadata(env_id: str | None, env_kwargs: dict) -> dict:
    """Metadata an exported policy needs to run outside the env (JSON-ready)."""
    setup = plant_setup(EnvConfig.from_kwargs(env_kwargs))
    cfg = setup.config
    return {
        "env_id": env_id, "env_kwargs": env_kwargs, "model": cfg.model,
        "actuator": cfg.actuator, "sample_time": cfg.dt,
        "measurements": list(setup.meas_names), "obs_offset": setup.obs_offset.tolist(),
        "obs_scale": setup.obs_scale.tolist(), "obs_clip": cfg.obs_clip,
        "cmd_nom": setup.cmd_nom, "cmd_span": setup.cmd_span,
        "cmd_limits": [setup.cmd_lo, setup.cmd_hi],
        "cmd_unit": "V" if cfg.actuator == "voltage" else "Pa",
        "input_names": list(setup.model.input_names), "u_nom": setup.u_nom.tolist(),
    }


class PolicyController:
    """A sampled controller running an exported deterministic policy.

    Parameters
    ----------
    policy : ExportedPolicy
        The policy; its ``meta`` must hold :func:`env_metadata`.

    Raises
    ------
    ModelError
        If the commanded input (``u_cmd`` / ``p_cmd``) is not an input of the model.

    Notes
    -----
    Simulate it on the env's model (``controller.setup.model``, the actuated model with
    sensor outputs), e.g. with :func:`plant.simulate.simulate` or the evaluation harness.
    """

    def __init__(self, policy: ExportedPolicy) -> None:
        meta = policy.meta
        missing = [k for k in ("measurements", "obs_offset", "obs_scale", "cmd_nom")
                   if k not in meta]
        if missing:
            raise ValueError(f"policy metadata lacks {missing}; export it with env_metadata")
        self.policy = policy
        self.measurements: tuple[str, ...] = tuple(meta["measurements"])
        self.sample_time: float | None = float(meta["sample_time"])
        self._offset = np.asarray(meta["obs_offset"], float)
        self._inv_scale = 1.0 / np.asarray(meta["obs_scale"], float)
        self._clip = float(meta["obs_clip"])
        self._nom, self._span = float(meta["cmd_nom"]), float(meta["cmd_span"])
        self._lo, self._hi = (float(v) for v in meta["cmd_limits"])
        self._u_nom = np.asarray(meta["u_nom"], float)
        cmd = {"voltage": "u_cmd", "pressure": "p_cmd"}.get(meta["actuator"])
        if cmd not in meta["input_names"]:
            raise ModelError(
                f"the policy commands {cmd!r} ({meta['actuator']} actuator), which is not "
                f"an input of its model (inputs {meta['input_names']})"
            )
        self.input_names: tuple[str, ...] = tuple(meta["input_names"])
        self._i = self.input_names.index(cmd)

    def reset(self) -> None:
        """The policy is static: nothing to reset."""

    def observation(self, y) -> np.ndarray:
        """The env's observation for measurements ``y`` (normalised, clipped, float32)."""
        t = (np.asarray(y, float) - self._offset) * self._inv_scale
        return np.clip(t, -self._clip, self._clip).astype(np.float32)

    def __call__(self, t: float, y) -> np.ndarray:
        """Absolute model input for measurements ``y`` (SI units)."""
        a = float(self.policy.forward(self.observation(y))[0])
        cmd = self._nom + a * self._span  # limits: enforced by the actuator model
        u = self._u_nom.copy()
        u[self._i] = cmd
        return u

    @property
    def setup(self) -> PlantSetup:
        """The env setup the policy was trained on."""
        return plant_setup(EnvConfig.from_kwargs(self.policy.meta["env_kwargs"]))


def load_policy_controller(path: str | Path) -> PolicyController:
    """Load ``policy.json``/``policy.npz`` (no pickle) as a controller."""
    return PolicyController(load_policy(path))
