"""Configuration of a track-brake environment and the per-configuration plant setup.

:class:`EnvConfig` holds every keyword argument of :class:`envs.track_brake.TrackBrakeEnv`
with its validation; :func:`plant_setup` builds, once per configuration (module-level
cache), everything that does not change between episodes or instances: the symbolic
model, the compiled integrator step, the nominal operating point, the limit cycle the
episodes may start on and the observation scales.

Actuators (README "Models") are those of :mod:`plant.actuators`, composed onto the base
model by substitution (no second set of equations), with the sensor outputs of
:mod:`plant.sensors`:

- ``voltage``: DC converter (first-order lag T_conv, limits [0, u_max] in the model),
  command input ``u_cmd`` = ``u_nom + a * u_span`` (default span 0.5 u_nom);
- ``pressure``: pneumatic cylinder (valve time constant T_p, rate limit, limits
  [0, p_max] in the model), command input ``p_cmd`` = ``p_nom + a * p_span`` with p_nom
  the pressure of the preset's cylinder force (:func:`plant.actuation.nominal_input`)
  and default span max(p_nom, p_max / 2) (5 bar with the default cylinder: the
  harness' pressure LQR needs ~4 bar RMS; commands below 0 are clipped by the model,
  a = -1 vents the cylinder); the source voltage stays at its
  nominal value.

``actuator_params`` overrides fields of :class:`plant.actuators.VoltageSupply` or
:class:`plant.actuators.PneumaticCylinder`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from envs.compiled import CompiledStep, compiled_step
from plant.actuation import actuated_model, input_limits, nominal_input
from plant.actuators import PneumaticCylinder, VoltageSupply
from plant.errors import ModelError, ParameterError
from plant.friction import MU_FIT_LEVELS
from plant.models import MODEL_NAMES, get_model
from plant.operating_point import OperatingPoint, find_steady_state
from plant.params import FIELD_SPECS, BrakeParams
from plant.presets import preset
from plant.symbolic import PARAM_NAMES, SymbolicModel, pack_params
from plant.units import bar_to_pa, kmh_to_ms

__all__ = ["ACTUATORS", "SCENARIOS", "EnvConfig", "PlantSetup", "plant_setup"]

ACTUATORS = ("voltage", "pressure")
SCENARIOS = ("constant", "braking")


@dataclass(frozen=True)
class EnvConfig:
    """Keyword arguments of the track-brake environment (SI units unless named).

    See :class:`envs.track_brake.TrackBrakeEnv` ("Arguments") for the meaning of each.
    """

    model: str = "single"
    actuator: str = "voltage"
    scenario: str = "constant"
    preset: str | None = None
    design: str = "original"
    speed_kmh: float = 7.2
    braking_start_kmh: float = 43.2
    deceleration: float = 1.0
    dt: float = 0.002
    n_sub: int = 2
    episode_time: float = 1.0
    start_on_limit_cycle: bool = True
    u_span: float | None = None
    p_span_bar: float | None = None
    actuator_params: tuple[tuple[str, float], ...] = ()
    measurements: tuple[str, ...] | None = None
    full_state: bool = False
    obs_noise: float = 0.0
    obs_delay: int = 0
    obs_stack: int = 1
    obs_clip: float = 10.0
    randomize: tuple[tuple[str, float, float], ...] | None = None
    init_noise: float = 0.05
    w_vib: float = 0.1
    w_def: float = 1.0
    w_u: float = 0.01
    tau_mean: float = 0.1
    alpha_max: float = 0.2
    overrides: tuple[tuple[str, Any], ...] = ()
    use_cc: bool | None = None

    @classmethod
    def from_kwargs(cls, kwargs: dict[str, Any]) -> EnvConfig:
        """Validate and normalise keyword arguments into a config.

        Raises
        ------
        ParameterError
            For an unknown keyword (the message lists the valid ones) or a bad value.
        ModelError
            For an unknown model, actuator or scenario.
        """
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(kwargs) - names)
        if unknown:
            raise ParameterError(
                f"unknown TrackBrakeEnv argument(s) {unknown}; valid: {', '.join(sorted(names))}"
            )
        kw = dict(kwargs)
        if kw.get("measurements") is not None:
            kw["measurements"] = tuple(kw["measurements"])
        if kw.get("randomize") is not None:
            rnd = kw["randomize"]
            items = rnd.items() if isinstance(rnd, dict) else [(r[0], r[1:]) for r in rnd]
            norm = []
            for name, rng in items:
                lo, hi = (float(v) for v in (rng if len(rng) == 2 else rng[0]))
                norm.append((str(name), lo, hi))
            kw["randomize"] = tuple(sorted(norm))
        if isinstance(kw.get("actuator_params"), dict):
            kw["actuator_params"] = tuple(sorted(kw["actuator_params"].items()))
        elif kw.get("actuator_params") is not None:
            kw["actuator_params"] = tuple(tuple(o) for o in kw["actuator_params"])
        if isinstance(kw.get("overrides"), dict):
            kw["overrides"] = tuple(sorted(kw["overrides"].items()))
        elif kw.get("overrides") is not None:
            kw["overrides"] = tuple(tuple(o) for o in kw["overrides"])
        cfg = cls(**kw)
        cfg.validate()
        return cfg

    def validate(self) -> None:
        """Check names and ranges; raise ParameterError/ModelError naming the field."""
        if self.model not in MODEL_NAMES:
            raise ModelError(
                f"model {self.model!r} is unknown; expected one of {', '.join(MODEL_NAMES)}"
            )
        if self.actuator not in ACTUATORS:
            raise ModelError(
                f"actuator {self.actuator!r} is unknown; expected one of {', '.join(ACTUATORS)}"
            )
        if self.scenario not in SCENARIOS:
            raise ModelError(
                f"scenario {self.scenario!r} is unknown; expected one of {', '.join(SCENARIOS)}"
            )
        positive = {
            "dt": self.dt, "episode_time": self.episode_time, "tau_mean": self.tau_mean,
            "alpha_max": self.alpha_max, "obs_clip": self.obs_clip,
            "deceleration": self.deceleration, "braking_start_kmh": self.braking_start_kmh,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"{name} = {value!r} must be finite and > 0")
        nonneg = {
            "speed_kmh": self.speed_kmh, "obs_noise": self.obs_noise, "w_vib": self.w_vib,
            "w_def": self.w_def, "w_u": self.w_u, "init_noise": self.init_noise,
        }
        for name in ("u_span", "p_span_bar"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ParameterError(f"{name} = {value!r} must be finite and > 0")
        for name, value in nonneg.items():
            if not (math.isfinite(value) and value >= 0):
                raise ParameterError(f"{name} = {value!r} must be finite and >= 0")
        if int(self.n_sub) != self.n_sub or self.n_sub < 1:
            raise ParameterError(f"n_sub = {self.n_sub!r} must be an integer >= 1")
        if int(self.obs_stack) != self.obs_stack or self.obs_stack < 1:
            raise ParameterError(f"obs_stack = {self.obs_stack!r} must be an integer >= 1")
        if int(self.obs_delay) != self.obs_delay or self.obs_delay < 0:
            raise ParameterError(f"obs_delay = {self.obs_delay!r} must be an integer >= 0")
        if self.dt / self.n_sub > 0.002:
            raise ParameterError(
                f"RK4 substep dt/n_sub = {self.dt / self.n_sub:g} s is too long; keep it "
                "<= 2 ms (26 Hz mode, 22 ms flux time constant)"
            )
        for name, lo, hi in self.randomize or ():
            if name not in FIELD_SPECS and name != "mu_k_level":
                raise ParameterError(
                    f"randomize: {name!r} is not a parameter of the lever models; valid: "
                    f"{', '.join(n for n in PARAM_NAMES)}"
                )
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ParameterError(f"randomize: range of {name!r} = ({lo}, {hi}) is invalid")

    @property
    def preset_name(self) -> str:
        """The parameter preset: ``thesis-ch4`` at constant speed, ``thesis-ch5`` braking."""
        if self.preset is not None:
            return self.preset
        return "thesis-ch4" if self.scenario == "constant" else "thesis-ch5"

    @property
    def n_steps(self) -> int:
        """Control periods per episode (the time limit)."""
        if self.scenario == "braking":
            return math.ceil(kmh_to_ms(self.braking_start_kmh) / self.deceleration / self.dt)
        return round(self.episode_time / self.dt)

    def replace(self, **changes: Any) -> EnvConfig:
        """Return a validated copy with ``changes``."""
        return EnvConfig.from_kwargs({**self.kwargs(), **changes})

    def kwargs(self) -> dict[str, Any]:
        """The config as keyword arguments."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(eq=False)
class PlantSetup:
    """Everything shared by all episodes and instances of one configuration.

    Attributes
    ----------
    config : EnvConfig
    model : SymbolicModel
    params : BrakeParams
        Nominal parameters (preset, overrides, speed, nominal cylinder force).
    p_nom : numpy.ndarray
        Packed nominal parameter vector.
    op : OperatingPoint
        Steady state at the nominal command.
    step : CompiledStep
        The compiled control period.
    y_names : tuple of str
        Outputs of ``step``: ``F_B``, the per-magnet brake forces (``vib_names``), the
        measurements, then the alpha states.
    vib_names : tuple of str
        The brake forces whose oscillation the reward penalises (one per magnet).
    lc_F_c_mean : numpy.ndarray
        Their means on the limit cycle (N).
    meas_names : tuple of str
        The observed signals.
    obs_offset, obs_scale : numpy.ndarray
        Normalisation: obs = (signal - offset) / scale.
    cmd_nom, cmd_span, cmd_lo, cmd_hi : float
        Nominal command, action scale and actuator limits (V or Pa).
    u_nom : numpy.ndarray
        Nominal model input vector.
    cmd_index : tuple of (str, int)
        Where the command goes: ``("u", i)`` model input or ``("p", i)`` parameter.
    lc_states : numpy.ndarray
        States over one limit-cycle period (rows), the episode start pool.
    lc_F_B_mean, lc_F_B_rms : float
        Mean brake force and RMS of the oscillating part of the per-magnet brake forces
        (root of the sum of squares) on the limit cycle (N).
    """

    config: EnvConfig
    model: SymbolicModel
    params: BrakeParams
    p_nom: np.ndarray
    op: OperatingPoint
    step: CompiledStep
    y_names: tuple[str, ...]
    vib_names: tuple[str, ...]
    lc_F_c_mean: np.ndarray
    meas_names: tuple[str, ...]
    obs_offset: np.ndarray
    obs_scale: np.ndarray
    cmd_nom: float
    cmd_span: float
    cmd_lo: float
    cmd_hi: float
    u_nom: np.ndarray
    cmd_index: tuple[str, int]
    v_index: int
    alpha_idx: tuple[int, ...]
    lc_states: np.ndarray
    lc_F_B_mean: float
    lc_F_B_rms: float
    lc_periodic: bool
    randomize: tuple[tuple[str, float, float], ...]

    @property
    def n_meas(self) -> int:
        """Number of observed signals."""
        return len(self.obs_scale)

    @property
    def n_obs(self) -> int:
        """Length of the observation vector (signals times ``obs_stack``)."""
        return len(self.obs_scale) * int(self.config.obs_stack)

    def episode_params(self, rng: np.random.Generator) -> tuple[np.ndarray, dict[str, float]]:
        """Sample the episode's parameter vector (domain randomisation) from ``rng``."""
        if not self.randomize:
            return self.p_nom.copy(), {}
        draws = {name: float(rng.uniform(lo, hi)) for name, lo, hi in self.randomize}
        fields = {k: v for k, v in draws.items() if k != "mu_k_level"}
        p = pack_params(self.params.replace(**fields)) if fields else self.p_nom.copy()
        if "mu_k_level" in draws:
            p[PARAM_NAMES.index("mu_k_level")] = draws["mu_k_level"]
        return p, draws

    def steady_F_B(self, p: np.ndarray, speeds: np.ndarray | None = None) -> np.ndarray:
        """Steady brake force (N) at the nominal command for parameters ``p``.

        With ``speeds`` (m/s) the steady value at each speed (braking reference).
        """
        from plant.operating_point import newton_solve

        model = self.model
        i_fb = model.output_names.index("F_B")
        speeds = np.atleast_1d(p[self.v_index] if speeds is None else speeds)
        out = np.empty(len(speeds))
        x = self.op.x.copy()
        for k, v in enumerate(speeds):
            pk = p.copy()
            pk[self.v_index] = v
            xk, _, ok = newton_solve(model, x, self.u_nom, pk)
            if ok:
                x = xk
            out[k] = float(np.asarray(model.h(x, self.u_nom, pk)).ravel()[i_fb])
        return out


def _default_randomize(params: BrakeParams) -> tuple[tuple[str, float, float], ...]:
    if params.friction_law == "fit":
        return (("mu_k_level", MU_FIT_LEVELS["low"].k_level, MU_FIT_LEVELS["high"].k_level),)
    return (("k_mu", 1.2 * params.k_mu, 0.8 * params.k_mu) if params.k_mu < 0
            else ("k_mu", 0.8 * params.k_mu, 1.2 * params.k_mu),
            ("mu_G", 0.9 * params.mu_G, 1.1 * params.mu_G))


def _default_measurements(model: SymbolicModel, actuator: str) -> tuple[str, ...]:
    """Stop force F_B, the coil (loop) currents, the strain-gauge bending moments
    M_bend_j and the actuator output (converter voltage u_conv or pressure p_cyl)."""
    currents = tuple(n for n in model.output_names if n == "i" or n.startswith("i_"))
    bending = tuple(n for n in model.output_names if n.startswith("M_bend"))
    act = ("u_conv",) if actuator == "voltage" else ("p_cyl",)
    return ("F_B", *currents, *bending, *act)


def _actuated(base: SymbolicModel, config: EnvConfig) -> SymbolicModel:
    fields = dict(config.actuator_params)
    cls = VoltageSupply if config.actuator == "voltage" else PneumaticCylinder
    valid = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(fields) - valid)
    if unknown:
        raise ParameterError(
            f"actuator_params {unknown} are not fields of {cls.__name__}; valid: "
            f"{', '.join(sorted(valid))}"
        )
    act = cls(**fields)
    if config.actuator == "voltage":
        return actuated_model(base, "voltage", supply=act)
    return actuated_model(base, "pressure", cylinder=act)


def _simulate(call, x_buf, xn_buf, n: int) -> np.ndarray:
    out = np.empty((n, len(x_buf)))
    for k in range(n):
        call()
        x_buf[:] = xn_buf
        out[k] = x_buf
    return out


@lru_cache(maxsize=32)
def plant_setup(config: EnvConfig) -> PlantSetup:
    """Build (once per configuration) the shared plant setup of an environment."""
    params = preset(config.preset_name).with_overrides(
        [f"{k}={v}" for k, v in config.overrides]
    )
    speed = config.speed_kmh if config.scenario == "constant" else config.braking_start_kmh
    params = params.replace(v=kmh_to_ms(speed))
    if config.scenario == "braking" and params.v_eps == 0:
        raise ParameterError(
            "scenario 'braking' reaches standstill; the preset needs v_eps > 0 (regularised "
            f"|v|), got v_eps = 0 with preset {config.preset_name!r}"
        )
    base = get_model(config.model, params, design=config.design)
    model = _actuated(base, config)
    p_nom = pack_params(params)
    u_nom = nominal_input(model, params)
    op = find_steady_state(model, params, u=u_nom)

    cmd_name = "u_cmd" if config.actuator == "voltage" else "p_cmd"
    i_cmd = model.input_names.index(cmd_name)
    lo, hi = input_limits(model)
    cmd_nom = float(u_nom[i_cmd])
    if config.actuator == "voltage":
        cmd_span = float(config.u_span if config.u_span is not None else 0.5 * cmd_nom)
    else:
        cmd_span = float(bar_to_pa(config.p_span_bar) if config.p_span_bar is not None
                         else max(cmd_nom, 0.5 * float(hi[i_cmd])))
    cmd_lo, cmd_hi = float(lo[i_cmd]), float(hi[i_cmd])
    cmd_index = ("u", i_cmd)

    if config.full_state:
        meas = tuple(model.state_names)
    else:
        meas = config.measurements or _default_measurements(model, config.actuator)
    alphas = tuple(n for n in model.state_names if n.startswith("alpha"))
    if len(model.magnet_names) > 1:
        vib = tuple(f"F_B_{m}" for m in model.magnet_names)
    else:
        vib = ("F_B",)
    y_names = ("F_B", *vib, *meas, *alphas)
    step = compiled_step(model, config.dt, config.n_sub, y_names, config.use_cc)

    # Limit cycle: open loop at the nominal command, from a perturbed steady state, at
    # the episode speed (constant) or at 20 km/h (braking: only for the scales).
    p_lc = p_nom.copy()
    v_index = PARAM_NAMES.index("v")
    if config.scenario == "braking":
        p_lc[v_index] = kmh_to_ms(20.0)
    x_buf = op.x.copy()
    a0 = model.state_names.index(alphas[0])
    x_buf[a0] += 1e-3
    xn_buf = np.zeros_like(x_buf)
    y_buf = np.zeros(len(y_names))
    u_buf = u_nom.copy()
    call = step.bind(x_buf, u_buf, p_lc, xn_buf, y_buf)
    n_settle = round(12.0 / config.dt)
    _simulate(call, x_buf, xn_buf, n_settle)
    n_rec = round(0.2 / config.dt)
    ys = np.empty((n_rec, len(y_names)))
    xs = np.empty((n_rec, len(x_buf)))
    for k in range(n_rec):
        call()
        x_buf[:] = xn_buf
        xs[k] = x_buf
        ys[k] = y_buf
    if not np.all(np.isfinite(xs)):
        raise ModelError(f"open-loop simulation of {config.model!r} diverged (no limit cycle)")
    F_c = ys[:, 1:1 + len(vib)]
    lc_mean = float(ys[:, 0].mean())
    lc_rms = float(np.sqrt(np.mean(np.sum((F_c - F_c.mean(axis=0)) ** 2, axis=1))))
    periodic = lc_rms > 1e-3 * abs(op.outputs["F_B"])

    # Observation scales: half the limit-cycle range, or a tenth of the steady value.
    y_ss = np.array([op.outputs[n] if n in op.outputs else op.state(n) for n in meas])
    nv = len(vib)
    sig = ys[:, 1 + nv:1 + nv + len(meas)]
    lc_mean_c = ys[:, 1:1 + nv].mean(axis=0)
    half = 0.5 * (sig.max(axis=0) - sig.min(axis=0))
    fallback = np.maximum(0.1 * np.abs(y_ss), 1e-6)
    scale = np.where(half > 1e-3 * fallback, half, fallback)

    return PlantSetup(
        config=config, model=model, params=params, p_nom=p_nom, op=op, step=step,
        y_names=y_names, vib_names=vib, lc_F_c_mean=lc_mean_c, meas_names=meas,
        obs_offset=y_ss, obs_scale=scale,
        cmd_nom=cmd_nom, cmd_span=cmd_span, cmd_lo=cmd_lo, cmd_hi=cmd_hi, u_nom=u_nom,
        cmd_index=cmd_index, v_index=v_index,
        alpha_idx=tuple(y_names.index(a, 1 + nv + len(meas)) for a in alphas),
        lc_states=xs if periodic else op.x[None, :].copy(), lc_F_B_mean=lc_mean,
        lc_F_B_rms=lc_rms, lc_periodic=bool(periodic),
        randomize=config.randomize if config.randomize is not None
        else _default_randomize(params),
    )
