"""Configuration of a track-brake environment and the per-configuration plant setup.

:class:`EnvConfig` holds every keyword argument of :class:`envs.track_brake.TrackBrakeEnv`
with its validation; :func:`plant_setup` builds, once per configuration (module-level
cache), everything that does not change between episodes or instances: the symbolic
model, the compiled control-period kernel (:mod:`envs.kernel`), the nominal operating
point, the limit cycle the episodes may start on and the observation scales.

Actuations (the named sets of :data:`plant.actuation.ACTUATIONS`, the same the
evaluation harness uses), composed onto the base model by substitution (no second set
of equations), with the sensor outputs of :mod:`plant.sensors`:

- ``voltage``: one DC converter for all coils (command ``u_cmd``);
- ``pressure``: one valve for all cylinders (``p_cmd``), the source voltage held;
- ``both``: both of the above;
- ``pressure-individual``: one valve + cylinder per magnet (``p_cmd_<m>``; per corner on
  the four-magnet models), the source voltage held;
- ``both-individual``: common converter + one cylinder per magnet;
- ``voltage-per-loop``: one converter per electrical loop (``u_cmd_<loop>``: ``A``,
  ``B`` on ``double-parallel``; ``AD``, ``BC`` on the original four-magnet wiring,
  ``AB``, ``CD`` with ``design="d3"``), the cylinder force held;
- ``both-individual-per-loop``: one converter per loop and one cylinder per magnet.

Each command channel c is ``nominal_c + a_c * span_c`` with the nominal voltage
``u_src`` of the preset (span ``u_span``, default 0.5 u_src) or the pressure of the
preset's cylinder force (:func:`plant.actuation.nominal_input`; span ``p_span_bar``,
default max(p_nom, p_max / 2)). ``actuator_params`` overrides fields of
:class:`plant.actuators.VoltageSupply` and/or :class:`plant.actuators.PneumaticCylinder`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Any

import casadi as ca
import numpy as np
from gymnasium.spaces import Box

from envs.compiled import CompiledFunction, compiled_function
from envs.driver import driver_source
from envs.kernel import K_HEAD, KernelLayout, env_kernel, obs_function
from plant.actuation import ACTUATIONS, actuated_model, input_limits, nominal_input
from plant.actuator_bases import individual_base, loop_source_base
from plant.actuators import PneumaticCylinder, VoltageSupply
from plant.errors import ModelError, ParameterError, unknown_choice
from plant.friction import MU_FIT_LEVELS
from plant.models import MODEL_NAMES, get_model
from plant.operating_point import OperatingPoint, find_steady_state
from plant.params import FIELD_SPECS, BrakeParams, check_field_value
from plant.presets import PRESETS, preset
from plant.sensors import default_noise
from plant.symbolic import PARAM_NAMES, SymbolicModel, pack_params
from plant.units import bar_to_pa, kmh_to_ms, ms_to_kmh

__all__ = ["ACTUATORS", "OBSERVE", "REWARDS", "SCENARIOS", "EnvConfig", "PlantSetup",
           "plant_setup"]

ACTUATORS: tuple[str, ...] = tuple(ACTUATIONS)
"""Actuations (:data:`plant.actuation.ACTUATIONS`)."""

SCENARIOS = ("constant", "braking")
"""``constant``: a constant-speed window; ``braking``: a stop to standstill."""

REWARDS = ("contract", "deficit")
"""``contract``: damping at the demanded mean force (two-sided force deviation and a
mean-command term); ``deficit``: the v0 reward (one-sided brake-force deficit)."""

OBSERVE = ("sensors", "legacy")
"""Default measurement sets (when ``measurements`` is not given): ``sensors`` = stop
forces per magnet, loop currents, strain gauges, accelerometers, actuator outputs;
``legacy`` = the v0 set (total F_B, loop currents, strain gauges, actuator outputs)."""

FRAME_MODELS = ("four-magnet",)
"""Flexible-frame models (stiff contacts, eigenvalues up to ~7e4 1/s): stepped by the
implicit trapezoidal :class:`plant.fixed_step.BatchedStep` (substep ``frame_h``,
default 0.1 ms, the frame braking run's step, docs/frame.md) instead of the kernel's
RK4; the kernel then only evaluates sensors, reward and accumulators."""

FRAME_NUDGE = 1e-4
"""Amplitude (m, lateral at the outward endpiece A1) of the asym2 mode nudge a frame
episode starts with, times U(-1, 1) * init_noise / 0.05 (the braking manoeuvre's 0.1 mm
at the default init_noise)."""

FRAME_SCALE_NOISE = 20.0
"""Frame observation scale: max(0.1 |steady value|, this times the sensor's noise
level) (no open-loop limit-cycle run at setup: a frame second costs ~2.5 CPU-s)."""


def _pair(value, name: str) -> tuple[float, float] | None:
    if value is None:
        return None
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} must be a pair (low, high)") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ParameterError(f"{name} = ({lo}, {hi}) must be finite with low <= high")
    return (lo, hi)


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
    observe: str = "sensors"
    obs_noise: float = 0.0
    sensor_noise: float = 0.0
    sensor_period: float | None = None
    obs_delay: int = 0
    obs_stack: int = 1
    obs_clip: float = 10.0
    randomize: tuple[tuple[str, float, float], ...] | None = None
    mu_levels: tuple[str, ...] | None = None
    speed_range_kmh: tuple[float, float] | None = None
    deceleration_range: tuple[float, float] | None = None
    init_noise: float = 0.05
    reward: str = "contract"
    w_vib: float = 0.1
    w_def: float = 1.0
    w_cmd: float = 1.0
    w_u: float = 0.01
    tau_mean: float = 0.1
    alpha_max: float = 0.2
    overrides: tuple[tuple[str, Any], ...] = ()
    use_cc: bool | None = None
    frame_h: float = 1e-4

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
        if kw.get("mu_levels") is not None:
            lv = kw["mu_levels"]
            kw["mu_levels"] = (lv,) if isinstance(lv, str) else tuple(lv)
        for name in ("speed_range_kmh", "deceleration_range"):
            kw[name] = _pair(kw.get(name), name)
        if kw.get("randomize") is not None:
            rnd = kw["randomize"]
            items = rnd.items() if isinstance(rnd, dict) else [(r[0], r[1:]) for r in rnd]
            norm = []
            for name, rng in items:
                pair = rng if len(rng) == 2 else rng[0]
                lohi = _pair(pair, f"randomize[{name!r}]")
                if lohi is None:
                    raise ParameterError(f"randomize[{name!r}] needs a range (lo, hi)")
                norm.append((str(name), *lohi))
            kw["randomize"] = tuple(sorted(norm))
        for name in ("actuator_params", "overrides"):
            if isinstance(kw.get(name), dict):
                kw[name] = tuple(sorted(kw[name].items()))
            elif kw.get(name) is not None:
                kw[name] = tuple(tuple(o) for o in kw[name])
        cfg = cls(**kw)
        cfg.validate()
        return cfg

    def validate(self) -> None:
        """Check names and ranges; raise ParameterError/ModelError naming the field."""
        if self.model not in MODEL_NAMES:
            raise unknown_choice("model", self.model, MODEL_NAMES)
        value: Any  # text fields first, then the numbers
        for field, value, valid in (("actuator", self.actuator, ACTUATORS),
                                    ("scenario", self.scenario, SCENARIOS),
                                    ("reward", self.reward, REWARDS),
                                    ("observe", self.observe, OBSERVE)):
            if value not in valid:
                raise unknown_choice(field, value, valid)
        if self.preset is not None and self.preset not in PRESETS:
            raise unknown_choice("preset", self.preset, PRESETS, error=ParameterError)
        positive = {
            "dt": self.dt, "episode_time": self.episode_time, "tau_mean": self.tau_mean,
            "alpha_max": self.alpha_max, "obs_clip": self.obs_clip,
            "deceleration": self.deceleration, "braking_start_kmh": self.braking_start_kmh,
            "frame_h": self.frame_h,
        }
        for name, value in positive.items():
            if not (math.isfinite(value) and value > 0):
                raise ParameterError(f"{name} = {value!r} must be finite and > 0")
        if self.scenario == "constant" and not self.speed_kmh > 0:  # also NaN
            # the limit cycle and the observation scales are taken at this speed; at
            # standstill the brake does not slide (no vibration, reward 0/0)
            raise ParameterError(f"speed_kmh = {self.speed_kmh!r} km/h must be > 0 for the "
                                 "constant-speed scenario (the brake slides on the rail)")
        nonneg = {
            "speed_kmh": self.speed_kmh, "obs_noise": self.obs_noise, "w_vib": self.w_vib,
            "w_def": self.w_def, "w_cmd": self.w_cmd, "w_u": self.w_u,
            "init_noise": self.init_noise, "sensor_noise": self.sensor_noise,
        }
        for name in ("u_span", "p_span_bar", "sensor_period"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ParameterError(f"{name} = {value!r} must be finite and > 0")
        for name, value in nonneg.items():
            if not (math.isfinite(value) and value >= 0):
                raise ParameterError(f"{name} = {value!r} must be finite and >= 0")
        if self.sensor_period is not None:
            m = self.sensor_period / self.dt
            if abs(m - round(m)) > 1e-9 or round(m) < 1:
                raise ParameterError(
                    f"sensor_period = {self.sensor_period!r} s must be a whole multiple of "
                    f"the control period dt = {self.dt!r} s"
                )
        if int(self.n_sub) != self.n_sub or self.n_sub < 1:
            raise ParameterError(f"n_sub = {self.n_sub!r} must be an integer >= 1")
        if int(self.obs_stack) != self.obs_stack or self.obs_stack < 1:
            raise ParameterError(f"obs_stack = {self.obs_stack!r} must be an integer >= 1")
        if int(self.obs_delay) != self.obs_delay or self.obs_delay < 0:
            raise ParameterError(f"obs_delay = {self.obs_delay!r} must be an integer >= 0")
        if self.model not in FRAME_MODELS and self.dt / self.n_sub > 0.002:
            raise ParameterError(
                f"RK4 substep dt/n_sub = {self.dt / self.n_sub:g} s is too long; keep it "
                "<= 2 ms (26 Hz mode, 22 ms flux time constant)"
            )
        for name, lo, hi in self.randomize or ():
            if name not in FIELD_SPECS and name != "mu_k_level":
                raise ParameterError(
                    f"randomize: {name!r} is not a parameter; valid: "
                    f"{', '.join(n for n in PARAM_NAMES)}"
                )
            for end in (lo, hi) if name in FIELD_SPECS else ():  # draws stay in range
                try:
                    check_field_value(name, end)
                except ParameterError as exc:
                    raise ParameterError(f"randomize[{name!r}] = ({lo!r}, {hi!r}): {exc}"
                                         ) from None
        for lvl in self.mu_levels or ():
            if lvl not in MU_FIT_LEVELS:
                raise ParameterError(
                    f"mu_levels: {lvl!r} is not a friction level; expected some of "
                    f"{', '.join(MU_FIT_LEVELS)}"
                )
        if self.mu_levels is not None and not self.mu_levels:
            raise ParameterError("mu_levels must name at least one level (or be None)")
        if self.speed_range_kmh is not None:
            if self.scenario != "constant":
                raise ParameterError("speed_range_kmh applies to scenario 'constant' only")
            if self.speed_range_kmh[0] <= 0:
                raise ParameterError(f"speed_range_kmh = {self.speed_range_kmh} must be > 0")
        if self.deceleration_range is not None:
            if self.scenario != "braking":
                raise ParameterError("deceleration_range applies to scenario 'braking' only")
            if self.deceleration_range[0] <= 0:
                raise ParameterError(
                    f"deceleration_range = {self.deceleration_range} must be > 0 m/s^2")

    @property
    def preset_name(self) -> str:
        """The parameter preset: ``thesis-ch4`` at constant speed, ``thesis-ch5`` braking."""
        if self.preset is not None:
            return self.preset
        return "thesis-ch4" if self.scenario == "constant" else "thesis-ch5"

    @property
    def n_steps(self) -> int:
        """Control periods per episode (the time limit; braking: the slowest stop)."""
        if self.scenario == "braking":
            dec = self.deceleration if self.deceleration_range is None \
                else self.deceleration_range[0]
            return math.ceil(kmh_to_ms(self.braking_start_kmh) / dec / self.dt - 1e-9)
        return round(self.episode_time / self.dt)

    @property
    def hold_steps(self) -> int:
        """Control periods per sensor sample (sample-and-hold)."""
        return 1 if self.sensor_period is None else round(self.sensor_period / self.dt)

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
        The actuated model with sensor outputs.
    params : BrakeParams
        Nominal parameters (preset, overrides, speed).
    p_nom : numpy.ndarray
        Packed nominal parameter vector.
    op : OperatingPoint
        Steady state at the nominal command.
    kernel : CompiledFunction
        The compiled control period (:func:`envs.kernel.env_kernel`).
    layout : KernelLayout
        Sizes of the kernel's vectors.
    k_nom : numpy.ndarray
        The kernel's constant vector (its ``F_dem`` entry is set per episode/period).
    vib_names : tuple of str
        The brake forces whose oscillation the reward penalises (one per magnet).
    lc_F_c_mean : numpy.ndarray
        Their means on the limit cycle (N).
    meas_names : tuple of str
        The observed signals.
    obs_offset, obs_scale : numpy.ndarray
        Normalisation: obs = (signal - offset) / scale.
    obs_noise_std : numpy.ndarray
        Noise per observed signal in normalised units (``sensor_noise`` times the
        sensor's SI level of :data:`plant.sensors.DEFAULT_NOISE`, plus ``obs_noise``).
    cmd_names : tuple of str
        Commanded model inputs, in action order.
    cmd_idx : tuple of int
        Their indices in the model inputs.
    cmd_nom_v, cmd_span_v, cmd_lo_v, cmd_hi_v : numpy.ndarray
        Nominal command, action scale and actuator limits per channel (V or Pa).
    u_nom : numpy.ndarray
        Nominal model input vector.
    lc_states : numpy.ndarray
        States over one limit-cycle period (rows), the episode start pool.
    lc_F_B_mean, lc_F_B_rms : float
        Mean brake force and RMS of the oscillating part of the per-magnet brake forces
        (root of the sum of squares) on the limit cycle (N).
    nudge : numpy.ndarray or None
        Frame: the asym2 mode nudge of :data:`FRAME_NUDGE` at the nominal point.
    frame : bool
        A flexible-frame env (:data:`FRAME_MODELS`): stepped outside the kernel.
    """

    config: EnvConfig
    model: SymbolicModel
    params: BrakeParams
    p_nom: np.ndarray
    op: OperatingPoint
    kernel: CompiledFunction
    layout: KernelLayout
    k_nom: np.ndarray
    vib_names: tuple[str, ...]
    lc_F_c_mean: np.ndarray
    meas_names: tuple[str, ...]
    obs_offset: np.ndarray
    obs_scale: np.ndarray
    obs_noise_std: np.ndarray
    cmd_names: tuple[str, ...]
    cmd_idx: tuple[int, ...]
    cmd_nom_v: np.ndarray
    cmd_span_v: np.ndarray
    cmd_lo_v: np.ndarray
    cmd_hi_v: np.ndarray
    u_nom: np.ndarray
    v_index: int
    alpha_names: tuple[str, ...]
    lc_states: np.ndarray
    lc_F_B_mean: float
    lc_F_B_rms: float
    lc_periodic: bool
    randomize: tuple[tuple[str, float, float], ...]
    nudge: np.ndarray | None = None
    frame: bool = False

    def make_stepper(self):
        """A new :class:`plant.fixed_step.BatchedStep` over one control period for a
        frame env (one per env instance: it keeps per-row Newton matrices), else None."""
        if not self.frame:
            return None
        from plant.fixed_step import BatchedStep

        return BatchedStep(self.model, self.config.dt, self.config.frame_h)

    def frame_advance(self, stepper, X: np.ndarray, U: np.ndarray, P: np.ndarray
                      ) -> np.ndarray:
        """States one period later for the rows ``X`` (N, n_x) of a frame env.

        If the implicit step fails for some row (its Newton iteration does not converge
        even with a fresh matrix: the frame has left any physical motion), every row is
        redone alone on a fresh stepper and the failed rows come back as NaN, which the
        kernel reports as lost integrity (the episode terminates with its penalty), so
        one bad plant does not stop the others (theirs is the same step to the Newton
        tolerance, from a fresh iteration matrix).
        """
        try:
            return stepper.step(X, U, P)
        except ModelError:
            alone = self.make_stepper()
            out = np.empty_like(X)
            for i in range(X.shape[0]):
                try:
                    out[i] = alone.step(X[i:i + 1], U[i:i + 1], P[i:i + 1])[0]
                except ModelError:
                    out[i] = np.nan
                alone.reset_rows()
            stepper.reset_rows()
            return out

    def command_inputs(self, A: np.ndarray) -> np.ndarray:
        """Model input rows for normalised actions ``A`` ((N, n_a) -> (N, n_u)), as the
        kernel computes them: nominal + clip(a, -1, 1) * span on the commanded inputs."""
        A = np.atleast_2d(A)
        U = np.tile(self.u_nom, (A.shape[0], 1))
        U[:, list(self.cmd_idx)] = self.cmd_nom_v + np.clip(A, -1.0, 1.0) * self.cmd_span_v
        return U

    @cached_property
    def obs_eval(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, Any]:
        """``(x, p, obs, call)``: buffers and the bound compiled call of the noise-free
        normalised observation (:func:`envs.kernel.obs_function`); fill ``x``, ``p``,
        call, read ``obs``."""
        lay = self.layout
        x, p, obs = np.zeros(lay.n_x), np.zeros(lay.n_p), np.zeros(lay.n_m)
        k = self.k_nom.copy()
        call = self.kernel.bind_extra("mtb_env_obs", x, p, k, obs)
        return x, p, obs, call

    @cached_property
    def newton_eval(self) -> tuple[Any, Any]:
        """``(fj, f)``: the lever model's right-hand side with its exact Jacobian and the
        right-hand side alone, compiled (:mod:`envs.compiled`, casadi VM without a
        compiler), on numpy arrays, for the episode steady states (:meth:`steady_solve`)."""
        m = self.model
        n = m.n_states
        fn = compiled_function(
            ("env_newton", m.name, id(m)),
            lambda: ca.Function("mtb_env_newton", [m.x, m.u, m.p],
                                [m.xdot, ca.reshape(ca.densify(ca.jacobian(m.xdot, m.x)),
                                                    n * n, 1)]),
            self.config.use_cc,
            lambda fn: ([ca.Function("mtb_env_rhs", [m.x, m.u, m.p], [m.xdot])], ""))
        x, u, p = np.zeros(n), np.zeros(m.n_inputs), np.zeros(int(m.p.numel()))
        fx, jac, fx2 = np.zeros(n), np.zeros(n * n), np.zeros(n)
        call_fj = fn.bind(x, u, p, fx, jac)
        call_f = fn.bind_extra("mtb_env_rhs", x, u, p, fx2)

        def fj(xv, uv, pv):
            x[:], u[:], p[:] = xv, uv, pv
            call_fj()
            return fx.copy(), jac.reshape(n, n, order="F").copy()

        def f(xv, uv, pv):
            x[:], u[:], p[:] = xv, uv, pv
            call_f()
            return fx2.copy()

        return fj, f

    @cached_property
    def meas_fn(self) -> ca.Function:
        """Casadi function (x, u, p) -> the observed signals (unnormalised)."""
        return self.model.output_fn(self.meas_names)

    @property
    def step(self) -> CompiledFunction:
        """The compiled control period (alias of ``kernel``)."""
        return self.kernel

    @property
    def n_act(self) -> int:
        """Number of command channels (action size)."""
        return len(self.cmd_idx)

    @property
    def n_meas(self) -> int:
        """Number of observed signals."""
        return len(self.obs_scale)

    @property
    def n_obs(self) -> int:
        """Length of the observation vector (signals times ``obs_stack``)."""
        return len(self.obs_scale) * int(self.config.obs_stack)

    def spaces(self) -> tuple[Box, Box]:
        """One plant's action space (each command scaled to [-1, 1]) and observation space
        (clipped at ``obs_clip``), both float32."""
        clip = self.config.obs_clip
        return (Box(-1.0, 1.0, (self.layout.n_a,), np.float32),
                Box(-clip, clip, (self.n_obs,), np.float32))

    def _single(self, name: str) -> float:
        if self.n_act != 1:
            raise ModelError(f"{name}: actuator {self.config.actuator!r} has {self.n_act} "
                             f"command channels ({', '.join(self.cmd_names)}); use "
                             f"{name}_v (one value per channel)")
        return float(getattr(self, f"{name}_v")[0])

    @property
    def cmd_nom(self) -> float:
        """Nominal command of a one-channel actuator (V or Pa)."""
        return self._single("cmd_nom")

    @property
    def cmd_span(self) -> float:
        """Action scale of a one-channel actuator (V or Pa)."""
        return self._single("cmd_span")

    @property
    def cmd_lo(self) -> float:
        """Lower command limit of a one-channel actuator."""
        return self._single("cmd_lo")

    @property
    def cmd_hi(self) -> float:
        """Upper command limit of a one-channel actuator."""
        return self._single("cmd_hi")

    @property
    def cmd_index(self) -> tuple[str, int]:
        """``("u", i)``: the model input of a one-channel actuator."""
        self._single("cmd_nom")
        return ("u", self.cmd_idx[0])

    def episode_params(self, rng: np.random.Generator) -> tuple[np.ndarray, dict[str, Any]]:
        """Sample the episode's parameter vector (domain randomisation) from ``rng``.

        Order of the draws (fixed, so a seed reproduces an episode): the ``randomize``
        ranges (sorted by name), the friction level, the speed (constant) or the
        deceleration (braking).
        """
        cfg = self.config
        draws: dict[str, Any] = {name: float(rng.uniform(lo, hi))
                                 for name, lo, hi in self.randomize}
        fields = {k: v for k, v in draws.items() if k != "mu_k_level"}
        p = pack_params(self.params.replace(**fields)) if fields else self.p_nom.copy()
        if "mu_k_level" in draws:
            p[PARAM_NAMES.index("mu_k_level")] = draws["mu_k_level"]
        if cfg.mu_levels is not None:
            lvl = cfg.mu_levels[int(rng.integers(len(cfg.mu_levels)))]
            draws["mu_level"] = lvl
            p[PARAM_NAMES.index("mu_k_level")] = MU_FIT_LEVELS[lvl].k_level
        if cfg.speed_range_kmh is not None:
            v_kmh = float(rng.uniform(*cfg.speed_range_kmh))
            draws["v_kmh"] = v_kmh
            p[self.v_index] = kmh_to_ms(v_kmh)
        if cfg.deceleration_range is not None:
            draws["deceleration"] = float(rng.uniform(*cfg.deceleration_range))
        return p, draws

    def steady_solve(self, x0: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, bool]:
        """Steady state at the nominal command for parameters ``p`` from ``x0``.

        Lever models: damped Newton with the step criterion
        (:func:`plant.operating_point.newton_solve`). Frame: the frame's residual
        criterion (plant/frame/steady.py: ‖f‖ reduced by 1e-12 or below
        ``RESIDUAL_ATOL``), continued along the straight parameter path from the nominal
        steady state if the direct solve fails (a new e_z or friction level moves the
        contact forces by kN).
        """
        if not self.frame:
            from plant.newton import damped_newton

            # plant.operating_point.newton_solve's iteration on the compiled functions
            fj, f = self.newton_eval
            r = damped_newton(self.model, x0, self.u_nom, p, step_tol=1e-13, max_iter=60,
                              fj=fj, f=f)
            return r.x, bool(r.converged and np.all(np.isfinite(r.x)))
        from plant.frame.steady import RESIDUAL_ATOL
        from plant.newton import damped_newton, parameter_continuation

        def solve(x, q):
            return damped_newton(self.model, x, self.u_nom, q, step_tol=None, res_rtol=1e-12,
                                 res_atol=RESIDUAL_ATOL, max_iter=50, min_lambda=1e-6,
                                 check_start=False)

        r = solve(np.asarray(x0, float), p)
        if r.converged and np.all(np.isfinite(r.x)):
            return r.x, True
        x, ok, _ = parameter_continuation(solve, self.op.x.copy(), self.p_nom, p)
        return x, bool(ok and np.all(np.isfinite(x)))

    def steady_F_B(self, p: np.ndarray, speeds: np.ndarray | None = None) -> np.ndarray:
        """Steady brake force (N) at the nominal command for parameters ``p``.

        With ``speeds`` (m/s) the steady value at each speed (braking reference).
        """
        model = self.model
        i_fb = model.output_names.index("F_B")
        speeds = np.atleast_1d(p[self.v_index] if speeds is None else speeds)
        out = np.empty(len(speeds))
        x = self.op.x.copy()
        for k, v in enumerate(speeds):
            pk = p.copy()
            pk[self.v_index] = v
            xk, ok = self.steady_solve(x, pk)
            if ok:
                x = xk
            out[k] = float(np.asarray(model.h(x, self.u_nom, pk)).ravel()[i_fb])
        return out


def _default_randomize(params: BrakeParams, config: EnvConfig
                       ) -> tuple[tuple[str, float, float], ...]:
    if params.friction_law == "fit":
        if config.mu_levels is not None:
            return ()
        return (("mu_k_level", MU_FIT_LEVELS["low"].k_level, MU_FIT_LEVELS["high"].k_level),)
    return (("k_mu", 1.2 * params.k_mu, 0.8 * params.k_mu) if params.k_mu < 0
            else ("k_mu", 0.8 * params.k_mu, 1.2 * params.k_mu),
            ("mu_G", 0.9 * params.mu_G, 1.1 * params.mu_G))


def default_measurements(model: SymbolicModel, observe: str) -> tuple[str, ...]:
    """The default observed signals of ``model`` (see :data:`OBSERVE`)."""
    outs = model.output_names
    currents = tuple(n for n in outs if n == "i" or n.startswith("i_"))
    bending = tuple(n for n in outs if n.startswith("M_bend") or n.startswith("bend_"))
    act = tuple(n for n in outs if n.startswith(("u_conv", "p_cyl")))
    if observe == "legacy":
        return ("F_B", *currents, *bending, *act)
    if len(model.magnet_names) > 1:
        stops = tuple(f"F_B_{m}" for m in model.magnet_names if f"F_B_{m}" in outs)
    else:
        stops = ("F_B",)
    acc = tuple(n for n in outs if n.startswith("acc_y"))
    return (*stops, *currents, *bending, *acc, *act)


def _actuated(config: EnvConfig, params: BrakeParams) -> SymbolicModel:
    fields = dict(config.actuator_params)
    with_supply, with_cyl = ACTUATIONS[config.actuator]
    classes = [c for c, on in ((VoltageSupply, with_supply), (PneumaticCylinder, with_cyl))
               if on]
    valid = {f.name: c for c in classes for f in dataclasses.fields(c)}
    unknown = sorted(set(fields) - set(valid))
    if unknown:
        raise ParameterError(
            f"actuator_params {unknown} are not fields of "
            f"{' or '.join(c.__name__ for c in classes)}; valid: {', '.join(sorted(valid))}"
        )
    supply = VoltageSupply(**{k: v for k, v in fields.items() if valid[k] is VoltageSupply}) \
        if with_supply else None
    cyl = PneumaticCylinder(**{k: v for k, v in fields.items()
                               if valid[k] is PneumaticCylinder}) if with_cyl else None
    act = config.actuator
    individual = "-individual" in act
    if act.endswith("-per-loop"):
        base = loop_source_base(config.model, params, config.design, cylinder_inputs=individual)
    elif individual:
        base = individual_base(config.model, params, config.design)
    else:
        base = get_model(config.model, params, design=config.design)
    return actuated_model(base, act, supply=supply, cylinder=cyl)


def _check_randomized(model: SymbolicModel, names) -> None:
    """Each randomised parameter must enter the model (else the draw does nothing)."""
    pnames = list(PARAM_NAMES)
    for name in names:
        if name not in pnames or not ca.depends_on(model.xdot, model.p[pnames.index(name)]):
            hint = (" (the pick-up welding offset enters only the flexible frame "
                    "'four-magnet')" if name == "e_z" else "")
            raise ParameterError(
                f"randomize: parameter {name!r} does not enter model {model.name!r}; "
                f"drawing it would change nothing{hint}"
            )


@lru_cache(maxsize=32)
def plant_setup(config: EnvConfig) -> PlantSetup:
    """Build (once per configuration) the shared plant setup of an environment."""
    frame = config.model in FRAME_MODELS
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
    if config.mu_levels is not None and params.friction_law != "fit":
        raise ParameterError(
            f"mu_levels needs the friction fit (2.3); preset {config.preset_name!r} has "
            f"friction_law = {params.friction_law!r} (use a thesis-ch5 preset or "
            "overrides={'friction_law': 'fit'})"
        )
    model = _actuated(config, params)
    p_nom = pack_params(params)
    u_nom = nominal_input(model, params)
    op = _frame_steady(model, params, u_nom) if frame else \
        find_steady_state(model, params, u=u_nom)
    randomize = config.randomize if config.randomize is not None \
        else _default_randomize(params, config)
    _check_randomized(model, [n for n, _, _ in randomize if n != "mu_k_level"])

    cmd_idx = tuple(i for i, n in enumerate(model.input_names)
                    if n.startswith(("u_cmd", "p_cmd")))
    cmd_names = tuple(model.input_names[i] for i in cmd_idx)
    lo_all, hi_all = input_limits(model)
    nom = np.array([u_nom[i] for i in cmd_idx])
    span = np.empty(len(cmd_idx))
    for j, (i, name) in enumerate(zip(cmd_idx, cmd_names, strict=True)):
        if name.startswith("u_cmd"):
            span[j] = config.u_span if config.u_span is not None else 0.5 * nom[j]
        else:
            span[j] = (bar_to_pa(config.p_span_bar) if config.p_span_bar is not None
                       else max(nom[j], 0.5 * float(hi_all[i])))
    lo = np.array([lo_all[i] for i in cmd_idx])
    hi = np.array([hi_all[i] for i in cmd_idx])

    if config.full_state:
        meas = tuple(model.state_names)
    else:
        meas = config.measurements or default_measurements(model, config.observe)
    alphas = tuple(n for n in model.state_names if n.startswith("alpha"))
    vib = tuple(f"F_B_{m}" for m in model.magnet_names if f"F_B_{m}" in model.outputs) \
        if len(model.magnet_names) > 1 else ("F_B",)
    integrator = "external" if frame else "rk4"
    key = ("env_kernel", model.name, id(model), float(config.dt), int(config.n_sub),
           cmd_idx, tuple(u_nom.tolist()), meas, vib, alphas, tuple(lo), tuple(hi),
           integrator)
    layout = KernelLayout(model.n_states, len(cmd_idx), int(model.p.numel()), len(meas),
                          len(vib))

    def build():
        return env_kernel(model, config.dt, config.n_sub, cmd_idx, u_nom, meas, vib,
                          alphas, lo, hi, integrator)[0]

    def with_extra(fn):
        # the first observation of an episode, and the step driver (envs/driver.py)
        return [obs_function(model, layout, meas, u_nom)], driver_source(fn, layout)

    kernel = compiled_function(key, build, config.use_cc, with_extra)
    fn = kernel.fn
    if int(fn.size1_in(3)) != layout.n_z or int(fn.size1_in(4)) != layout.n_k \
            or int(fn.n_in()) != 6:
        raise ModelError("internal: kernel layout mismatch")  # pragma: no cover
    v_index = list(PARAM_NAMES).index("v")

    y_ss = np.array([op.outputs[n] if n in op.outputs else op.state(n) for n in meas])
    if frame:
        from plant.frame.linear_modes import mode_nudge

        F_c = np.array([[op.outputs[n] for n in vib]])
        lc_mean, lc_rms, periodic = float(op.outputs["F_B"]), 0.0, False
        xs = op.x[None, :].copy()
        nudge = mode_nudge(model, op, "asym2", FRAME_NUDGE)
        levels = np.array([_noise_level(n) for n in meas])
        scale = np.maximum(np.maximum(0.1 * np.abs(y_ss), FRAME_SCALE_NOISE * levels),
                           1e-6)
    else:
        nudge = None
        F_c, lc_mean, lc_rms, periodic, xs, scale = _limit_cycle(
            config, model, op, kernel, layout, nom, span, meas, vib, alphas, u_nom, p_nom,
            v_index, y_ss)
    noise = np.full(len(meas), config.obs_noise)
    if config.sensor_noise > 0:
        noise = noise + config.sensor_noise * np.array(
            [_noise_level(n) for n in meas]) / scale

    k_nom = _k_vector(layout, float(op.outputs["F_B"]), config, nom, span, y_ss, 1.0 / scale,
                      noise, clip=config.obs_clip)
    return PlantSetup(
        config=config, model=model, params=params, p_nom=p_nom, op=op, kernel=kernel,
        layout=layout, k_nom=k_nom, vib_names=vib, lc_F_c_mean=F_c.mean(axis=0),
        meas_names=meas, obs_offset=y_ss, obs_scale=scale, obs_noise_std=noise,
        cmd_names=cmd_names, cmd_idx=cmd_idx, cmd_nom_v=nom, cmd_span_v=span,
        cmd_lo_v=lo, cmd_hi_v=hi, u_nom=u_nom, v_index=v_index, alpha_names=alphas,
        lc_states=xs if periodic else op.x[None, :].copy(), lc_F_B_mean=lc_mean,
        lc_F_B_rms=lc_rms, lc_periodic=bool(periodic), randomize=randomize,
        nudge=nudge, frame=frame,
    )


def _limit_cycle(config: EnvConfig, model: SymbolicModel, op: OperatingPoint,
                 kernel: CompiledFunction, layout: KernelLayout, nom, span, meas, vib,
                 alphas, u_nom, p_nom, v_index, y_ss):
    """Open-loop limit cycle of a lever model and the observation scales.

    Open loop at the nominal command, from a perturbed steady state, at the episode
    speed (constant) or at 20 km/h (braking: only for the scales), 12 s then 0.2 s
    recorded. Scales: half the limit-cycle range, or a tenth of the steady value.
    """
    p_lc = p_nom.copy()
    if config.scenario == "braking":
        p_lc[v_index] = kmh_to_ms(20.0)
    k_raw = _k_vector(layout, float(op.outputs["F_B"]), config, nom, span,
                      np.zeros(len(meas)), np.ones(len(meas)), np.zeros(len(meas)),
                      clip=1e300)
    X = op.x.copy()
    X[model.state_names.index(alphas[0])] += 1e-3
    A = np.zeros(layout.n_a)
    Z = np.zeros(layout.n_z)
    Xn, Zn = np.zeros_like(X), np.zeros_like(Z)
    OBS, R, INFO = np.zeros(len(meas)), np.zeros(1), np.zeros(layout.n_info)
    call = kernel.bind(X, A, p_lc, Z, k_raw, np.zeros(len(meas)), Xn, Zn, OBS, R, INFO)
    for _ in range(round(12.0 / config.dt)):
        call()
        X[:] = Xn
    n_rec = round(0.2 / config.dt)
    sig = np.empty((n_rec, len(meas)))
    xs = np.empty((n_rec, len(X)))
    for k in range(n_rec):
        call()
        X[:] = Xn
        xs[k] = X
        sig[k] = OBS
    if not np.all(np.isfinite(xs)):
        raise ModelError(f"open-loop simulation of {config.model!r} diverged (no limit cycle)")
    out_fn = model.output_fn(("F_B", *vib))
    ys = np.array([np.asarray(out_fn(x, u_nom, p_lc)).ravel() for x in xs])
    F_c = ys[:, 1:]
    lc_mean = float(ys[:, 0].mean())
    lc_rms = float(np.sqrt(np.mean(np.sum((F_c - F_c.mean(axis=0)) ** 2, axis=1))))
    periodic = lc_rms > 1e-3 * abs(op.outputs["F_B"])
    half = 0.5 * (sig.max(axis=0) - sig.min(axis=0))
    fallback = np.maximum(0.1 * np.abs(y_ss), 1e-6)
    scale = np.where(half > 1e-3 * fallback, half, fallback)
    return F_c, lc_mean, lc_rms, periodic, (xs if periodic else op.x[None, :].copy()), scale


def _frame_steady(model: SymbolicModel, params: BrakeParams, u: np.ndarray
                  ) -> OperatingPoint:
    """Steady state of the frame, continued in the speed from 20 km/h (where friction
    selects the outward-endpiece contact branch; above ~30 km/h at e_z = 0.8 mm a plain
    solve can land on the statically unstable inward-endpiece branch)."""
    v20 = kmh_to_ms(20.0)
    op = find_steady_state(model, params.replace(v=v20), u=u)
    if abs(params.v - v20) < 1e-9:
        return op
    x = op.x
    n_cont = 1 + int(np.ceil(abs(ms_to_kmh(params.v) - 20.0) / 5))
    for v in np.linspace(v20, params.v, n_cont)[1:]:
        op = find_steady_state(model, params.replace(v=float(v)), u=u, x0=x)
        x = op.x
    return op


def _noise_level(name: str) -> float:
    """SI noise level of a sensor; states without a sensor family get none."""
    try:
        return default_noise(name)
    except ModelError:
        return 0.0


def _k_vector(lay: KernelLayout, F_dem: float, config: EnvConfig, nom, span, offset,
              inv_scale, noise_std, clip: float) -> np.ndarray:
    from envs.reward import ema_gain

    head = {
        "F_dem": F_dem, "gain": ema_gain(config.dt, config.tau_mean), "w_vib": config.w_vib,
        "w_def": config.w_def, "w_cmd": config.w_cmd if config.reward == "contract" else 0.0,
        "w_u": config.w_u, "two_sided": 1.0 if config.reward == "contract" else 0.0,
        "alpha_max": config.alpha_max, "obs_clip": clip,
    }
    k = np.concatenate([[head[n] for n in K_HEAD], nom, span, offset, inv_scale, noise_std])
    assert k.size == lay.n_k
    return np.ascontiguousarray(k, dtype=float)
