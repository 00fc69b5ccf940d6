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

__all__ = ["PolicyController", "env_metadata", "load_policy_controller", "register_policy"]


def env_metadata(env_id: str | None, env_kwargs: dict) -> dict:
    """Metadata an exported policy needs to run outside the env (JSON-ready)."""
    setup = plant_setup(EnvConfig.from_kwargs(env_kwargs))
    cfg = setup.config
    return {
        "env_id": env_id, "env_kwargs": env_kwargs, "model": cfg.model,
        "actuator": cfg.actuator, "sample_time": cfg.dt,
        "measurements": list(setup.meas_names), "obs_offset": setup.obs_offset.tolist(),
        "obs_scale": setup.obs_scale.tolist(), "obs_clip": cfg.obs_clip,
        "obs_stack": int(cfg.obs_stack),
        "cmd_nom": setup.cmd_nom, "cmd_span": setup.cmd_span,
        "cmd_limits": [setup.cmd_lo, setup.cmd_hi],
        "cmd_unit": "V" if cfg.actuator == "voltage" else "Pa",
        "input_names": list(setup.model.input_names), "u_nom": setup.u_nom.tolist(),
        "nominal_inputs": _nominal_inputs(setup),
    }


def _nominal_inputs(setup: PlantSetup) -> dict[str, float]:
    """Nominal values of every actuator input (voltage and pressure) for the env's
    parameters, so a policy can drive a model with both actuators."""
    from plant.actuation import actuated_model, nominal_input
    from plant.models import get_model

    cfg = setup.config
    both = actuated_model(get_model(cfg.model, setup.params, design=cfg.design), "both",
                          sensors=False)
    return dict(zip(both.input_names, nominal_input(both, setup.params).tolist()))


class PolicyController:
    """A sampled controller running an exported deterministic policy.

    Parameters
    ----------
    policy : ExportedPolicy
        The policy; its ``meta`` must hold :func:`env_metadata`.
    input_names : sequence of str, optional
        Inputs of the model the controller drives (default: the env's model). E.g. the
        harness' model with both actuators, ``("u_cmd", "p_cmd")``.
    nominal : dict of str to float, optional
        Values of the inputs the policy does not command (default: their nominal
        values for the env's parameter set).

    Raises
    ------
    ModelError
        If the commanded input (``u_cmd`` / ``p_cmd``) is not an input of the model.

    Notes
    -----
    Simulate it on the env's model (``controller.setup.model``, the actuated model with
    sensor outputs), e.g. with :func:`plant.simulate.simulate` or the evaluation harness.
    """

    def __init__(self, policy: ExportedPolicy, input_names=None,
                 nominal: dict[str, float] | None = None) -> None:
        meta = policy.meta
        missing = [k for k in ("measurements", "obs_offset", "obs_scale", "cmd_nom")
                   if k not in meta]
        if missing:
            raise ModelError(f"policy metadata lacks {missing}; export it with env_metadata")
        self.policy = policy
        self.measurements: tuple[str, ...] = tuple(meta["measurements"])
        self.sample_time: float | None = float(meta["sample_time"])
        self._offset = np.asarray(meta["obs_offset"], float)
        self._inv_scale = 1.0 / np.asarray(meta["obs_scale"], float)
        self._clip = float(meta["obs_clip"])
        self._n_stack = int(meta.get("obs_stack", 1))
        if policy.n_obs != len(self._offset) * self._n_stack:
            raise ModelError(
                f"policy takes {policy.n_obs} observations but its metadata describes "
                f"{len(self._offset)} signals x obs_stack {self._n_stack}"
            )
        self._hist: list[np.ndarray] = []
        self._nom, self._span = float(meta["cmd_nom"]), float(meta["cmd_span"])
        self._lo, self._hi = (float(v) for v in meta["cmd_limits"])
        cmd = {"voltage": "u_cmd", "pressure": "p_cmd"}.get(meta["actuator"])
        names = tuple(input_names) if input_names is not None else tuple(meta["input_names"])
        if cmd not in names:
            raise ModelError(
                f"the policy commands {cmd!r} ({meta['actuator']} actuator), which is not "
                f"an input of the model (inputs {list(names)})"
            )
        values = {**dict(zip(meta["input_names"], meta["u_nom"])),
                  **meta.get("nominal_inputs", {}), **(nominal or {})}
        missing = [n for n in names if n != cmd and n not in values]
        if missing:
            raise ModelError(f"no nominal value for input(s) {missing}; pass nominal=")
        self.input_names: tuple[str, ...] = names
        self._i = names.index(cmd)
        self._u_nom = np.array([self._nom if n == cmd else float(values[n]) for n in names])
        self.controlled: tuple[int, ...] = (self._i,)
        self.name = f"rl-{meta.get('algo', 'policy').lower()}"

    def reset(self) -> None:
        """Forget the observation history (``obs_stack`` > 1)."""
        self._hist = []

    def observation(self, y) -> np.ndarray:
        """The env's observation for measurements ``y`` (normalised, clipped, float32)."""
        t = (np.asarray(y, float) - self._offset) * self._inv_scale
        return np.clip(t, -self._clip, self._clip).astype(np.float32)

    def __call__(self, t: float, y) -> np.ndarray:
        """Absolute model input for measurements ``y`` (SI units)."""
        obs = self.observation(y)
        if self._n_stack > 1:
            # history of the last obs_stack observations, filled at the first call like
            # the env's reset
            self._hist = [*(self._hist or [obs] * self._n_stack)[1:], obs]
            obs = np.concatenate(self._hist)
        a = float(self.policy.forward(obs)[0])
        cmd = self._nom + a * self._span  # limits: enforced by the actuator model
        u = self._u_nom.copy()
        u[self._i] = cmd
        return u

    @property
    def G(self) -> np.ndarray:
        """Linearisation du_cmd/dy (SI) at the steady measurements (central differences
        of the policy in float64), for linear closed-loop analysis of the harness.

        With ``obs_stack`` > 1 this is the static (DC) gain only: every stacked copy is
        perturbed alike, so the rate information the history carries is not in G.
        """
        y0 = np.asarray(self.policy.meta["obs_offset"], float)
        n = len(y0)
        G = np.zeros((1, n))
        for k in range(n):
            h = 1e-4 / self._inv_scale[k]
            yp, ym = y0.copy(), y0.copy()
            yp[k] += h
            ym[k] -= h
            op = np.tile(np.clip((yp - self._offset) * self._inv_scale, -self._clip,
                                 self._clip), self._n_stack)
            om = np.tile(np.clip((ym - self._offset) * self._inv_scale, -self._clip,
                                 self._clip), self._n_stack)
            da = (self.policy.forward(op, np.float64)[0] - self.policy.forward(om, np.float64)[0])
            G[0, k] = self._span * da / (2 * h)
        return G

    @property
    def setup(self) -> PlantSetup:
        """The env setup the policy was trained on."""
        return plant_setup(EnvConfig.from_kwargs(self.policy.meta["env_kwargs"]))


def load_policy_controller(path: str | Path, input_names=None,
                           nominal: dict[str, float] | None = None) -> PolicyController:
    """Load ``policy.json``/``policy.npz`` (no pickle) as a controller."""
    return PolicyController(load_policy(path), input_names, nominal)


POLICY_META_KEYS = ("measurements", "obs_offset", "obs_scale", "obs_clip", "cmd_nom",
                    "cmd_span", "cmd_limits", "actuator", "input_names", "u_nom",
                    "sample_time")
"""Metadata a policy export needs to run as a controller of the harness."""


def register_policy(name: str, path: str | Path) -> str:
    """Make an exported policy a controller of the evaluation harness.

    Adds the factory ``rl-<name>`` to :data:`controllers.catalogue.CONTROLLERS`, so
    ``controllers.evaluation.evaluate("rl-<name>", scenario, ...)`` (and ``mtbctl
    evaluate``) run it beside LQR/LQG and the passive designs, on the same scenarios,
    noise seeds and metrics. The harness' model has both actuators: the input the policy
    does not command stays at its nominal value (the harness' operating point).

    Returns
    -------
    str
        The controller name.
    """
    from controllers import catalogue

    policy = load_policy(path)
    missing = [k for k in POLICY_META_KEYS if k not in policy.meta]
    if missing:
        raise ModelError(f"policy {path}: metadata lacks {missing}; export it with "
                         "mtbctl export-policy or mtbctl train")
    key = f"rl-{name}"

    def factory(lp, model, p_design, Ts):
        nominal = dict(zip(model.input_names, np.asarray(lp.op.u, float).tolist()))
        return PolicyController(policy, model.input_names, nominal)

    catalogue.CONTROLLERS[key] = factory
    return key
