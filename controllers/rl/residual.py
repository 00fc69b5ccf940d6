"""Residual policy around the fixed washout LQR (residual policy learning).

The frame's best in-contract fixed-gain controller is the washout LQR on the four
corner pressures (``lqr-pressure-hp``: full-state feedback ``u = u_op - K (y - z)``
behind a 50 ms washout, controllers/washout.py). A policy trained from scratch does not
reach it, and a student cloned from it can at best equal it (docs/envs.md). Residual
policy learning (Johannink et al. 2019; Silver et al. 2018) keeps the controller and
learns only a correction::

    u = u_LQR-hp(y) + pi_theta(y, v)

with ``pi_theta = 0`` at ``theta = 0``: training starts exactly at the LQR, and every
step of it is judged on the true objective.

The residual is linear in physically grouped features, scheduled over the vehicle
speed v (:class:`ResidualLQR`). The state is split into groups (:data:`GROUPS`):

- ``pos``: frame coordinates with a static value that moves with e_z, mu and v
  (left/right symmetric modes);
- ``pos0``: frame coordinates that are zero at every steady state (the left/right
  antisymmetric modes of the symmetric frame: the asym1/asym2 motion the stops feel);
- ``vel``: modal velocities (zero at every steady state);
- ``flux``: the eight circuit fluxes;
- ``pcyl``: cylinder pressures (steady value = the nominal command);
- ``other``: the converter voltage (base LQR only).

With ``e = y - z`` (what the washout LQR sees) and ``rho = z - x_ref`` (the washout's
memory of the signals whose steady value ``x_ref`` is known, groups ``pos0``, ``vel``,
``pcyl``) and ``s = (v - v_design) / v_scale``, state j of group g contributes

    du = -K[:, j] * ((1 + alpha_g + beta_g s) e_j + (gamma_g + delta_g s) rho_j).

``alpha_g``, ``beta_g`` re-weight (and schedule over v) the LQR's own feedback of a
group; ``gamma_g``, ``delta_g`` give back what the washout removes from signals that
carry no static offset (gamma = 1: that group fed back without washout; the washout
starts at the first measurement, so after an initial displacement the washout LQR
first holds the frame *at* the displaced position). The static command stays the
nominal one at every steady state (e = 0 and rho = 0 there), so F_B,eq stays at the
demand. All coefficients zero = the washout LQR exactly (tested).

:class:`ResidualController` runs a policy in the evaluation harness (controller
protocol: ``measurements`` = the plant's states plus the speed sensor ``v_vcl``);
:meth:`ResidualLQR.save` writes it pickle-free as JSON, MATLAB .mat and a C header.

References
----------
T. Johannink et al., "Residual reinforcement learning for robot control", ICRA 2019.
T. Silver et al., "Residual policy learning", arXiv:1812.06298, 2018.
H. Mania, A. Guy, B. Recht, "Simple random search of static linear policies is
competitive for reinforcement learning", NeurIPS 2018 (the training method of
experiments/rl/frame_residual.py).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from controllers.c_source import c_comment, c_double, c_ident, c_string
from plant.atomic_io import atomic_target, atomic_write_text
from plant.errors import ModelError

__all__ = ["B_GROUPS", "C_GROUPS", "FORMAT", "GROUPS", "ResidualController", "ResidualLQR",
           "ResidualRunner", "classify_states", "load_residual"]

GROUPS = ("pos", "pos0", "vel", "flux", "pcyl", "other")
"""State groups of the residual (see the module docstring)."""
B_GROUPS = ("pos", "pos0", "vel", "flux", "pcyl")
"""Groups whose LQR feedback the residual re-weights (alpha, beta)."""
C_GROUPS = ("pos0", "vel", "pcyl")
"""Groups with a known steady value: the washout's memory is fed back (gamma, delta)."""
FORMAT = "mtbctl-residual-policy"
FORMAT_VERSION = 1


def classify_states(state_names: Sequence[str], steady_states: np.ndarray,
                    p_nominal: float, tol: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """Group codes (index into :data:`GROUPS`) and reference values per state.

    Parameters
    ----------
    state_names : sequence of str
        The plant's states (frame naming: ``q_*``, ``qd_*``, ``phi_*``, ``p_cyl_*``).
    steady_states : array (n_ops, n_x)
        Steady states at several operating points (different e_z, mu, v): a frame
        coordinate whose magnitude stays below ``tol`` in all of them is ``pos0``.
    p_nominal : float
        Nominal cylinder pressure (Pa), the steady value of ``p_cyl_*``.
    """
    X = np.atleast_2d(np.asarray(steady_states, float))
    if X.shape[1] != len(state_names) or X.shape[0] < 2:
        raise ModelError(f"steady_states has shape {X.shape}; need >= 2 operating points "
                         f"of {len(state_names)} states")
    grp = np.empty(len(state_names), int)
    ref = np.zeros(len(state_names))
    for j, n in enumerate(state_names):
        if n.startswith("qd_"):
            g = "vel"
        elif n.startswith("q_"):
            g = "pos0" if float(np.max(np.abs(X[:, j]))) < tol else "pos"
        elif n.startswith("phi_"):
            g = "flux"
        elif n.startswith("p_cyl"):
            g, ref[j] = "pcyl", float(p_nominal)
        else:
            g = "other"
        grp[j] = GROUPS.index(g)
    return grp, ref


def _coef(theta: Mapping[str, Any], n_rows: int) -> dict[str, np.ndarray]:
    """Coefficient tables (n_rows, len(GROUPS)) from per-group values (or rows)."""
    out = {}
    for k in ("alpha", "beta", "gamma", "delta"):
        a = np.asarray(theta[k], float)
        out[k] = np.broadcast_to(a, (n_rows, len(GROUPS))) if a.ndim == 1 else a
    return out


@dataclass
class ResidualLQR:
    """The washout LQR plus a linear, speed-scheduled residual (module docstring).

    Attributes
    ----------
    name : str
        Policy name.
    state_names : tuple of str
        The measured states (order of ``K``'s columns); the measurement vector is these
        states followed by the speed ``speed_name``.
    K : array (n_a, n_x)
        The washout LQR's gains (SI: Pa per state unit) for ``commands``.
    group : array of int (n_x,)
        Group code of each state (index into :data:`GROUPS`).
    x_ref : array (n_x,)
        Known steady value of the states of :data:`C_GROUPS` (0 elsewhere).
    washout_a : float
        Washout pole ``exp(-Ts / tau)``.
    alpha, beta, gamma, delta : array (len(GROUPS),)
        Residual coefficients per group (see the module docstring).
    v_design, v_scale : float
        Speed feature ``s = (v - v_design) / v_scale`` (m/s).
    commands : tuple of str
        Commanded inputs (action order); ``cmd_nom`` their nominal values (Pa).
    input_names : tuple of str
        All inputs of the plant the controller drives; ``u_nom`` their nominal values.
    sample_time : float
        Control period (s).
    meta : dict
        Training record, design of the base LQR, units.
    """

    name: str
    state_names: tuple[str, ...]
    K: np.ndarray
    group: np.ndarray
    x_ref: np.ndarray
    washout_a: float
    alpha: np.ndarray
    beta: np.ndarray
    gamma: np.ndarray
    delta: np.ndarray
    v_design: float
    v_scale: float
    commands: tuple[str, ...]
    cmd_nom: np.ndarray
    input_names: tuple[str, ...]
    u_nom: np.ndarray
    sample_time: float
    speed_name: str = "v_vcl"
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.state_names = tuple(self.state_names)
        self.commands = tuple(self.commands)
        self.input_names = tuple(self.input_names)
        self.K = np.asarray(self.K, float)
        self.group = np.asarray(self.group, int)
        for k in ("x_ref", "alpha", "beta", "gamma", "delta", "cmd_nom", "u_nom"):
            setattr(self, k, np.asarray(getattr(self, k), float))
        self.validate()

    def validate(self) -> None:
        """Check shapes, finiteness, groups and names; raise ModelError naming the field."""
        n_a, n_x = len(self.commands), len(self.state_names)
        checks = {"K": (self.K, (n_a, n_x)), "group": (self.group, (n_x,)),
                  "x_ref": (self.x_ref, (n_x,)), "cmd_nom": (self.cmd_nom, (n_a,)),
                  "u_nom": (self.u_nom, (len(self.input_names),))}
        for k in ("alpha", "beta", "gamma", "delta"):
            checks[k] = (getattr(self, k), (len(GROUPS),))
        for k, (a, shape) in checks.items():
            if a.shape != shape:
                raise ModelError(f"residual policy {k} has shape {a.shape}; expected {shape}")
            if not np.all(np.isfinite(a)):
                raise ModelError(f"residual policy {k} is not finite")
        if n_x and (self.group.min() < 0 or self.group.max() >= len(GROUPS)):
            raise ModelError(f"residual policy group codes must lie in 0..{len(GROUPS) - 1}")
        bad = [c for c in self.commands if c not in self.input_names]
        if bad:
            raise ModelError(f"residual policy commands {bad} are not inputs "
                             f"{list(self.input_names)}")
        for k in ("washout_a", "v_scale", "sample_time"):
            v = float(getattr(self, k))
            ok = 0.0 <= v < 1.0 if k == "washout_a" else v > 0
            if not (np.isfinite(v) and ok):
                raise ModelError(f"residual policy {k} = {v!r} is out of range")
        for k in ("gamma", "delta"):
            off = [GROUPS[i] for i in range(len(GROUPS))
                   if GROUPS[i] not in C_GROUPS and getattr(self, k)[i] != 0]
            if off:
                raise ModelError(f"residual policy {k} must be 0 on groups without a known "
                                 f"steady value, not on {off}")

    @property
    def measurements(self) -> tuple[str, ...]:
        """Measurement names: the states, then the speed."""
        return (*self.state_names, self.speed_name)

    @property
    def theta(self) -> dict[str, np.ndarray]:
        """The residual coefficients."""
        return {k: getattr(self, k).copy() for k in ("alpha", "beta", "gamma", "delta")}

    def with_theta(self, theta: Mapping[str, Any], name: str | None = None,
                   meta: dict | None = None) -> ResidualLQR:
        """A copy with other residual coefficients (and name / extra metadata)."""
        d = self.to_dict()
        d.update({k: np.asarray(v, float).tolist() for k, v in theta.items()})
        if name is not None:
            d["name"] = name
        if meta:
            d["meta"] = {**d["meta"], **meta}
        return ResidualLQR.from_dict(d)

    def commands_du(self, e: np.ndarray, rho: np.ndarray, s: np.ndarray,
                    theta: Mapping[str, Any] | None = None) -> np.ndarray:
        """Command deviations (N, n_a) in Pa from the washout deviation ``e``, the
        washout memory ``rho`` (N, n_x) and the speed feature ``s`` (N,); ``theta``:
        per-row coefficients (each (N, len(GROUPS))) instead of the policy's own."""
        n = e.shape[0]
        c = _coef(self.theta if theta is None else theta, n)
        g = self.group
        s = np.asarray(s, float)[:, None]
        wb = 1.0 + c["alpha"][:, g] + c["beta"][:, g] * s
        wc = c["gamma"][:, g] + c["delta"][:, g] * s
        return -((wb * e + wc * rho) @ self.K.T)

    # --- files ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Every number and name (JSON-ready; doubles round-trip exactly)."""
        return {"format": FORMAT, "format_version": FORMAT_VERSION, "name": self.name,
                "groups": list(GROUPS), "state_names": list(self.state_names),
                "speed_name": self.speed_name, "measurements": list(self.measurements),
                "K": self.K.tolist(), "group": self.group.tolist(),
                "x_ref": self.x_ref.tolist(), "washout_a": float(self.washout_a),
                "alpha": self.alpha.tolist(), "beta": self.beta.tolist(),
                "gamma": self.gamma.tolist(), "delta": self.delta.tolist(),
                "v_design": float(self.v_design), "v_scale": float(self.v_scale),
                "commands": list(self.commands), "cmd_nom": self.cmd_nom.tolist(),
                "input_names": list(self.input_names), "u_nom": self.u_nom.tolist(),
                "sample_time": float(self.sample_time), "meta": self.meta}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ResidualLQR:
        """Rebuild (and validate) from :meth:`to_dict` output."""
        if d.get("format") != FORMAT:
            raise ModelError(f"not a residual policy export (format = {d.get('format')!r})")
        if list(d.get("groups", GROUPS)) != list(GROUPS):
            raise ModelError(f"residual policy groups {d.get('groups')} differ from "
                             f"{list(GROUPS)}")
        return cls(str(d["name"]), tuple(d["state_names"]), np.asarray(d["K"], float),
                   np.asarray(d["group"], int), np.asarray(d["x_ref"], float),
                   float(d["washout_a"]), np.asarray(d["alpha"], float),
                   np.asarray(d["beta"], float), np.asarray(d["gamma"], float),
                   np.asarray(d["delta"], float),
                   float(d["v_design"]), float(d["v_scale"]), tuple(d["commands"]),
                   np.asarray(d["cmd_nom"], float), tuple(d["input_names"]),
                   np.asarray(d["u_nom"], float), float(d["sample_time"]),
                   str(d.get("speed_name", "v_vcl")), dict(d.get("meta", {})))

    def save(self, directory: str | Path, stem: str = "policy") -> dict[str, Path]:
        """Write ``stem.json``, ``stem.mat`` and ``stem.h`` atomically (no pickle)."""
        from scipy.io import savemat

        directory = Path(directory)
        d = self.to_dict()
        js = atomic_write_text(directory / f"{stem}.json", json.dumps(d, indent=1) + "\n")
        mat = directory / f"{stem}.mat"
        variables: dict[str, Any] = {k: np.asarray(d[k], float) for k in (
            "K", "x_ref", "alpha", "beta", "gamma", "delta", "cmd_nom", "u_nom")}
        variables.update(group=np.asarray(self.group, float), washout_a=self.washout_a,
                         v_design=self.v_design, v_scale=self.v_scale,
                         sample_time=self.sample_time,
                         measurements=np.array(list(self.measurements), dtype=object),
                         commands=np.array(list(self.commands), dtype=object),
                         input_names=np.array(list(self.input_names), dtype=object),
                         groups=np.array(list(GROUPS), dtype=object),
                         metadata_json=json.dumps(d))
        with atomic_target(mat) as tmp:
            savemat(str(tmp), variables, appendmat=False, do_compression=True)
        h = atomic_write_text(directory / f"{stem}.h", self.c_header())
        return {"json": js, "mat": mat, "h": h}

    def c_header(self, prefix: str | None = None) -> str:
        """C99 header: the gains, groups and coefficients as static arrays and

        .. code-block:: c

            void <prefix>_reset(<prefix>_state *s);
            void <prefix>_update(<prefix>_state *s, const double *y, double *u);

        ``y``: the measurements (states then speed, SI, ``<PREFIX>_MEASUREMENTS``
        order), ``u``: all plant inputs (SI, ``<PREFIX>_INPUTS``), once per sample; the
        same arithmetic as :class:`ResidualRunner` in double precision. Limits are not
        applied (the valves clip)."""
        p = c_ident(prefix or f"mtbctl_{self.name}")
        P = p.upper()
        n_x, n_a, n_u = len(self.state_names), len(self.commands), len(self.input_names)
        idx = [self.input_names.index(c) for c in self.commands]

        def arr(name: str, values, ctype: str = "double") -> str:
            v = np.ravel(np.asarray(values))
            if ctype == "int":
                body = ", ".join(str(int(x)) for x in v)
            else:
                body = ", ".join(c_double(float(x)) for x in v)
            return f"static const {ctype} {p}_{name}[{max(v.size, 1)}] = {{{body}}};\n"

        L = [f"/* mtbctl residual policy export: {c_comment(self.name)}.\n"
             " * Washout LQR (full state, washout pole a) plus a linear residual scheduled\n"
             " * over the speed: du = -K[:, j] ((1 + alpha_g + beta_g s) e_j\n"
             " *                        + (gamma_g + delta_g s) rho_j),\n"
             " * e = y - z, rho = z - x_ref, s = (v - v_design) / v_scale, z <- a z + (1 - a) y\n"
             " * (z starts at the first measurement). Call update once per sample.\n */\n",
             f"#ifndef {P}_H\n#define {P}_H\n\n",
             f"#define {P}_NX {n_x}\n#define {P}_NY {n_x + 1}\n#define {P}_NA {n_a}\n"
             f"#define {P}_NU {n_u}\n#define {P}_SAMPLE_TIME {c_double(self.sample_time)}\n",
             f"#define {P}_MEASUREMENTS {c_string(','.join(self.measurements))}\n",
             f"#define {P}_INPUTS {c_string(','.join(self.input_names))}\n\n",
             arr("K", self.K), arr("group", self.group, "int"), arr("x_ref", self.x_ref),
             arr("alpha", self.alpha), arr("beta", self.beta), arr("gamma", self.gamma),
             arr("delta", self.delta), arr("cmd_nom", self.cmd_nom), arr("u_nom", self.u_nom),
             arr("controlled", idx, "int"),
             f"static const double {p}_washout_a = {c_double(self.washout_a)};\n",
             f"static const double {p}_v_design = {c_double(self.v_design)};\n",
             f"static const double {p}_v_scale = {c_double(self.v_scale)};\n\n",
             f"typedef struct {{ double z[{n_x}]; int started; }} {p}_state;\n\n",
             f"static void {p}_reset({p}_state *s) {{ s->started = 0; }}\n\n",
             f"""static void {p}_update({p}_state *s, const double *y, double *u)
{{
    double du[{n_a}], sv = (y[{n_x}] - {p}_v_design) / {p}_v_scale;
    int i, j;
    if (!s->started) {{
        for (j = 0; j < {n_x}; ++j) s->z[j] = y[j];
        s->started = 1;
    }}
    for (i = 0; i < {n_a}; ++i) du[i] = 0.0;
    for (j = 0; j < {n_x}; ++j) {{
        int g = {p}_group[j];
        double e = y[j] - s->z[j], rho = s->z[j] - {p}_x_ref[j];
        double w = (1.0 + {p}_alpha[g] + {p}_beta[g] * sv) * e
                   + ({p}_gamma[g] + {p}_delta[g] * sv) * rho;
        for (i = 0; i < {n_a}; ++i) du[i] -= {p}_K[i * {n_x} + j] * w;
    }}
    for (j = 0; j < {n_x}; ++j)
        s->z[j] = {p}_washout_a * s->z[j] + (1.0 - {p}_washout_a) * y[j];
    for (i = 0; i < {n_u}; ++i) u[i] = {p}_u_nom[i];
    for (i = 0; i < {n_a}; ++i) u[{p}_controlled[i]] = {p}_cmd_nom[i] + du[i];
}}

#endif /* {P}_H */
"""]
        return "".join(L)


def load_residual(path: str | Path) -> ResidualLQR:
    """Load a residual policy from its ``policy.json``."""
    path = Path(path)
    try:
        d = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ModelError(f"residual policy {path} cannot be loaded: {exc}") from None
    if not isinstance(d, dict):
        raise ModelError(f"residual policy {path} is not a JSON object")
    try:
        return ResidualLQR.from_dict(d)
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"residual policy {path}: {type(exc).__name__}: {exc}") from None


class ResidualRunner:
    """The policy for N plants at once (training rollouts; the harness uses N = 1).

    :meth:`step` takes the measurements ``Y`` (N, n_x + 1: states, speed) and returns
    the command deviations (N, n_a) in Pa, advancing the washout; ``theta`` gives every
    row its own coefficients (each (N, len(GROUPS))), e.g. the perturbations of a
    random search.
    """

    def __init__(self, policy: ResidualLQR, n_rows: int) -> None:
        self.policy = policy
        self.z = np.zeros((int(n_rows), len(policy.state_names)))
        self.started = np.zeros(int(n_rows), bool)

    def reset(self, rows: Sequence[int] | np.ndarray | None = None) -> None:
        """Forget the washout state of ``rows`` (default: all)."""
        if rows is None:
            self.started[:] = False
        else:
            self.started[np.asarray(list(rows), int)] = False

    def step(self, Y: np.ndarray, theta: Mapping[str, Any] | None = None) -> np.ndarray:
        pol = self.policy
        n_x = len(pol.state_names)
        Y = np.atleast_2d(np.asarray(Y, float))
        x, v = Y[:, :n_x], Y[:, n_x]
        new = ~self.started
        if new.any():
            self.z[new] = x[new]
            self.started[new] = True
        e = x - self.z
        rho = self.z - pol.x_ref
        du = pol.commands_du(e, rho, (v - pol.v_design) / pol.v_scale, theta)
        self.z = pol.washout_a * self.z + (1.0 - pol.washout_a) * x
        return du


class ResidualController:
    """A :class:`ResidualLQR` as a sampled controller of the evaluation harness.

    ``measurements`` = the policy's states and the speed sensor; ``__call__(t, y)``
    returns every plant input (the commanded pressures ``cmd_nom + du``, the others
    at their nominal values). The command is not clipped (the valves limit it).

    Parameters
    ----------
    policy : ResidualLQR
    input_names : sequence of str, optional
        Inputs of the plant driven (default: the policy's).
    nominal : dict, optional
        Values of the inputs the policy does not command (default: the policy's
        ``u_nom``).
    """

    kind = "residual-policy"

    def __init__(self, policy: ResidualLQR, input_names=None,
                 nominal: Mapping[str, float] | None = None) -> None:
        self.policy = policy
        names = tuple(input_names) if input_names is not None else policy.input_names
        absent = [c for c in policy.commands if c not in names]
        if absent:
            raise ModelError(f"the residual policy commands {absent}, which are not inputs "
                             f"of the model (inputs {list(names)})")
        values = {**dict(zip(policy.input_names, policy.u_nom.tolist())), **(nominal or {})}
        missing = [n for n in names if n not in policy.commands and n not in values]
        if missing:
            raise ModelError(f"no nominal value for input(s) {missing}; pass nominal=")
        self.input_names = names
        self._idx = np.array([names.index(c) for c in policy.commands], int)
        self._u = np.array([0.0 if n in policy.commands else float(values[n]) for n in names])
        self._u[self._idx] = policy.cmd_nom
        self.controlled = tuple(int(i) for i in self._idx)
        self.measurements = policy.measurements
        self.sample_time: float | None = policy.sample_time
        self.name = policy.name
        self.design_info = {"type": "residual-policy", "base": policy.meta.get("base"),
                            "theta": {k: v.tolist() for k, v in policy.theta.items()}}
        self._run = ResidualRunner(policy, 1)

    def reset(self) -> None:
        """Forget the washout state."""
        self._run.reset()

    def lti_at(self, v: float) -> tuple:
        """Discrete linear form at the frozen speed ``v`` (m/s), for the harness'
        closed-loop eigenvalues (:func:`controllers.closed_loop.controller_lti`):
        ``(Ac, Bc, Cc, Dc, measurements, controlled)`` with the washout memory as the
        controller state, z+ = a z + (1 - a) dy, du = K diag(w_b - w_c) z
        - K diag(w_b) dy (the speed enters only through the gains)."""
        pol = self.policy
        s = (float(v) - pol.v_design) / pol.v_scale
        g = pol.group
        wb = 1.0 + pol.alpha[g] + pol.beta[g] * s
        wc = pol.gamma[g] + pol.delta[g] * s
        n = len(pol.state_names)
        a = pol.washout_a
        return (a * np.eye(n), (1.0 - a) * np.eye(n), pol.K * (wb - wc), -pol.K * wb,
                pol.state_names, self.controlled)

    def __call__(self, t: float, y) -> np.ndarray:
        du = self._run.step(np.asarray(y, float)[None, :])[0]
        u = self._u.copy()
        u[self._idx] = self.policy.cmd_nom + du
        return u
