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

__all__ = ["PolicyController", "env_metadata", "load_policy_controller", "policy_commands",
           "register_policy"]

_LEGACY_COMMANDS = {"voltage": ("u_cmd",), "pressure": ("p_cmd",)}


def policy_commands(meta: dict) -> tuple[str, ...]:
    """The model inputs a policy commands, in action order (``meta["commands"]``, or
    ``u_cmd`` / ``p_cmd`` for exports of a single-actuator env)."""
    if meta.get("commands"):
        return tuple(str(c) for c in meta["commands"])
    try:
        return _LEGACY_COMMANDS[meta["actuator"]]
    except KeyError:
        raise ValueError(f"policy metadata names no commanded inputs (actuator "
                         f"{meta.get('actuator')!r}, no 'commands')") from None


def env_metadata(env_id: str | None, env_kwargs: dict) -> dict:
    """Metadata an exported policy needs to run outside the env (JSON-ready).

    ``commands`` lists the commanded model inputs in action order; ``cmd_nom``,
    ``cmd_span`` are per channel (V or Pa), ``cmd_limits`` [lo, hi] (per channel if
    more than one).
    """
    setup = plant_setup(EnvConfig.from_kwargs(env_kwargs))
    cfg = setup.config
    names = tuple(getattr(setup, "cmd_names", ()))
    if names:
        nom, span = setup.cmd_nom_v.tolist(), setup.cmd_span_v.tolist()
        lo, hi = setup.cmd_lo_v.tolist(), setup.cmd_hi_v.tolist()
    else:  # an env with one command channel
        names = _LEGACY_COMMANDS[cfg.actuator]
        nom, span, lo, hi = ([v] for v in (setup.cmd_nom, setup.cmd_span, setup.cmd_lo,
                                           setup.cmd_hi))
    single = len(names) == 1
    return {
        "env_id": env_id, "env_kwargs": env_kwargs, "model": cfg.model,
        "design": getattr(cfg, "design", "original"),
        "actuator": cfg.actuator, "sample_time": cfg.dt, "commands": list(names),
        "measurements": list(setup.meas_names), "obs_offset": setup.obs_offset.tolist(),
        "obs_scale": setup.obs_scale.tolist(), "obs_clip": cfg.obs_clip,
        "obs_stack": int(cfg.obs_stack),
        "cmd_nom": nom[0] if single else nom, "cmd_span": span[0] if single else span,
        "cmd_limits": [lo[0], hi[0]] if single else [lo, hi],
        "cmd_unit": ["V" if n.startswith("u_") else "Pa" for n in names],
        "input_names": list(setup.model.input_names), "u_nom": setup.u_nom.tolist(),
        "nominal_inputs": _nominal_inputs(setup),
        "units": {n: setup.model.units.get(n, "") for n in
                  (*setup.meas_names, *setup.model.input_names)},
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
        tau = meta.get("obs_highpass_tau")
        if tau is not None and not float(tau) > 0:
            raise ModelError(f"policy metadata obs_highpass_tau = {tau!r} s must be > 0")
        self._hp_tau: float | None = None if tau is None else float(tau)
        self._hp_a = (float(np.exp(-self.sample_time / self._hp_tau))
                      if self._hp_tau is not None else None)
        self._z: np.ndarray | None = None
        self.commands: tuple[str, ...] = policy_commands(meta)
        n_c = len(self.commands)
        self._nom = np.broadcast_to(np.asarray(meta["cmd_nom"], float), (n_c,)).copy()
        self._span = np.broadcast_to(np.asarray(meta["cmd_span"], float), (n_c,)).copy()
        if policy.n_act != n_c:
            raise ValueError(f"policy has {policy.n_act} actions but its metadata names "
                             f"{n_c} commanded input(s) {list(self.commands)}")
        names = tuple(input_names) if input_names is not None else tuple(meta["input_names"])
        absent = [c for c in self.commands if c not in names]
        if absent:
            raise ModelError(
                f"the policy commands {absent} ({meta.get('actuator')} actuator), which "
                f"is not an input of the model (inputs {list(names)})"
            )
        values = {**dict(zip(meta["input_names"], meta["u_nom"])),
                  **meta.get("nominal_inputs", {}), **(nominal or {})}
        missing = [n for n in names if n not in self.commands and n not in values]
        if missing:
            raise ModelError(f"no nominal value for input(s) {missing}; pass nominal=")
        self.input_names: tuple[str, ...] = names
        self._idx = np.array([names.index(c) for c in self.commands], dtype=int)
        self._u_nom = np.array([float(values[n]) if n not in self.commands else 0.0
                                for n in names])
        self._u_nom[self._idx] = self._nom
        self.nominal = {n: float(v) for n, v in zip(names, self._u_nom)}
        self.controlled: tuple[int, ...] = tuple(int(i) for i in self._idx)
        self.name = str(meta.get("name") or f"rl-{meta.get('algo', 'policy').lower()}")
        self.design_info: dict = {
            "plant": {k: meta.get(k) for k in ("env_id", "model", "actuator", "env_kwargs")},
            "algo": meta.get("algo"), "type": "rl-policy",
            "operating_point": {"y": dict(zip(self.measurements, self._offset.tolist())),
                                "u": dict(zip(names, self._u_nom.tolist()))},
            "units": dict(meta.get("units", {})),
            "observation": "clip((y - y_op) / scale, +-obs_clip), stacked obs_stack times"
            if self._hp_tau is None else
            "o = clip((y - y_op) / scale, +-obs_clip); h = clip(o - z, +-obs_clip), "
            "z <- a z + (1 - a) o (washout, z starts at the first o), stacked obs_stack "
            "times",
            "command": "u[commands] = cmd_nom + action * cmd_span (limits: actuator model)",
        }

    kind = "policy"

    def to_dict(self) -> dict:
        """Exact content (for controllers/export.py): weights, normalisation, scaling."""
        p = self.policy
        return {
            "kind": self.kind, "name": self.name, "sample_time": self.sample_time,
            "measurements": list(self.measurements), "input_names": list(self.input_names),
            "controlled": list(self.controlled), "commands": list(self.commands),
            "u_nom": self._u_nom.tolist(), "nominal": dict(self.nominal),
            "obs_offset": self._offset.tolist(), "obs_inv_scale": self._inv_scale.tolist(),
            "obs_clip": self._clip, "obs_stack": self._n_stack,
            "obs_highpass_a": self._hp_a,
            "cmd_nom": self._nom.tolist(), "cmd_span": self._span.tolist(),
            "policy": p.to_dict(),
        }

    @classmethod
    def from_dict(cls, d, design=None) -> PolicyController:
        """Rebuild from :meth:`to_dict` output (no pickle: numbers and names only)."""
        pol = ExportedPolicy.from_dict(d["policy"])
        c = cls(pol, d["input_names"], d.get("nominal"))
        c.name = str(d["name"])
        if design is not None:
            c.design_info = dict(design)
        return c

    def reset(self) -> None:
        """Forget the observation history (``obs_stack`` > 1) and the washout state."""
        self._hist = []
        self._z = None

    def features(self, y) -> np.ndarray:
        """The policy input for measurements ``y`` (advances the washout and history):
        the env's observation, high-passed if the metadata names ``obs_highpass_tau``
        (exactly :class:`controllers.rl.imitation.ObsHighpass`), stacked ``obs_stack``
        times."""
        obs = self.observation(y)
        if self._hp_a is not None:
            o = obs.astype(float)
            if self._z is None:
                self._z = o.copy()
            obs = np.clip(o - self._z, -self._clip, self._clip).astype(np.float32)
            self._z = self._hp_a * self._z + (1.0 - self._hp_a) * o
        if self._n_stack > 1:
            # history of the last obs_stack observations, filled at the first call like
            # the env's reset
            self._hist = [*(self._hist or [obs] * self._n_stack)[1:], obs]
            obs = np.concatenate(self._hist)
        return obs

    def observation(self, y) -> np.ndarray:
        """The env's observation for measurements ``y`` (normalised, clipped, float32)."""
        t = (np.asarray(y, float) - self._offset) * self._inv_scale
        return np.clip(t, -self._clip, self._clip).astype(np.float32)

    def __call__(self, t: float, y) -> np.ndarray:
        """Absolute model input for measurements ``y`` (SI units)."""
        a = self.policy.forward(self.features(y))
        u = self._u_nom.copy()
        u[self._idx] = self._nom + a * self._span  # limits: enforced by the actuator model
        return u

    @property
    def G(self) -> np.ndarray:
        """Linearisation du_cmd/dy (SI) at the steady measurements (central differences
        of the policy in float64), for linear closed-loop analysis of the harness.

        With ``obs_stack`` > 1 this is the static (DC) gain only: every stacked copy is
        perturbed alike, so the rate information the history carries is not in G. With
        ``obs_highpass_tau`` it is the gain above the washout corner (the high-passed
        input perturbed by the same step; the washout's own lag is not in G, and the
        policy's static gain is zero).
        """
        y0 = self._offset
        n = len(y0)
        G = np.zeros((len(self.commands), n))
        for k in range(n):
            h = 1e-4 / self._inv_scale[k]
            yp, ym = y0.copy(), y0.copy()
            yp[k] += h
            ym[k] -= h
            op = np.tile(np.clip((yp - self._offset) * self._inv_scale, -self._clip,
                                 self._clip), self._n_stack)
            om = np.tile(np.clip((ym - self._offset) * self._inv_scale, -self._clip,
                                 self._clip), self._n_stack)
            da = (self.policy.forward(op, np.float64) - self.policy.forward(om, np.float64))
            G[:, k] = self._span * da / (2 * h)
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

    A residual policy export (:mod:`controllers.rl.residual`, ``format``
    ``mtbctl-residual-policy``) runs as a :class:`~controllers.rl.residual.ResidualController`
    on the plant's states and the speed sensor.

    Returns
    -------
    str
        The controller name.
    """
    import json

    from controllers import catalogue
    from controllers.rl.residual import FORMAT, ResidualController, load_residual

    key = f"rl-{name}"
    try:
        head = json.loads(Path(path).with_suffix(".json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        head = None
    if isinstance(head, dict) and head.get("format") == FORMAT:
        residual = load_residual(Path(path).with_suffix(".json"))

        def make_residual(lp, model, p_design, Ts):
            states = [n for n in residual.state_names if n not in model.state_names]
            if states:
                raise ModelError(f"residual policy {path}: states {states[:5]} are not "
                                 f"states of the harness model {model.name!r}")
            nominal = dict(zip(model.input_names, np.asarray(lp.op.u, float).tolist()))
            return ResidualController(residual, model.input_names, nominal)

        catalogue.CONTROLLERS[key] = make_residual
        return key
    policy = load_policy(path)
    missing = [k for k in POLICY_META_KEYS if k not in policy.meta]
    if missing:
        raise ModelError(f"policy {path}: metadata lacks {missing}; export it with "
                         "mtbctl export-policy or mtbctl train")

    def factory(lp, model, p_design, Ts):
        nominal = dict(zip(model.input_names, np.asarray(lp.op.u, float).tolist()))
        return PolicyController(policy, model.input_names, nominal)

    catalogue.CONTROLLERS[key] = factory
    return key
