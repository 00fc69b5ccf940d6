"""Sensors: measured signals as model outputs, and a measurement layer with noise.

Two parts:

1. :func:`add_sensor_outputs` adds the signals a brake control unit can measure as
   outputs of a symbolic model (the base outputs already hold the coil currents ``i``
   / ``i_<loop>`` and the stop/brake force ``F_B`` / ``F_B_<magnet>``):

   - ``M_bend`` / ``M_bend_<m>`` (N m): strain-gauge bending moment at the lever joint,
     the moment of the frame spring c_rot alpha_j (proportional to the frame deflection);
   - ``acc_y`` / ``acc_y_<m>`` (m/s^2): lateral acceleration of the magnet at the
     contact point, l alpha_j'';
   - ``v_vcl`` (m/s): vehicle speed (the parameter ``v``, e.g. from the odometry);
   - every state under its own name (idealised state measurement for state feedback,
     so states and outputs can be measured together).

2. :class:`SensorSet` turns true output values into measurements: additive Gaussian
   noise (seeded :class:`numpy.random.Generator`), a sample rate with sample-and-hold,
   optional quantisation and bias. :class:`MeasuredController` wraps any controller
   (plant/control_protocol.py) so that it sees the measurements instead of the true
   outputs; it is itself a controller, so the simulator needs no change.

Default noise levels (:data:`DEFAULT_NOISE`, one standard deviation, SI) are typical of
industrial transducers at the Table 4.1 operating point (i = 10 A, F_B = 2.9 kN):
current 0.02 A (0.2 %), force 10 N (0.35 %), bending moment 5 N m, acceleration
0.5 m/s^2, speed 0.05 m/s. Frame family (``four-magnet``): strain-gauge proxies
``bend_*`` 1 µm (a deflection proxy: with a parabolic bend of a rod of length L = 1.4 m
and section height h = 0.1 m the surface strain is 4 h δ / L², so 1 µm ≈ 0.2 µε, a
good bridge amplifier), magnet lateral positions ``y_*`` 1 µm (eddy-current
displacement sensor), stop forces 10 N as above (the frame's are ≈ 16 kN, 0.06 %),
idealised modal-coordinate measurements ``q_*`` 1e-7 (mass-normalised, ≈ 1e-7 m at a
magnet) and ``qd_*`` 1e-4 (1/s).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from plant.errors import ModelError, ParameterError
from plant.model_info import frame_info, is_frame
from plant.symbolic import PARAM_NAMES, SymbolicModel

__all__ = [
    "DEFAULT_NOISE",
    "MeasuredController",
    "Sensor",
    "SensorSet",
    "add_sensor_outputs",
    "default_noise",
]

DEFAULT_NOISE: dict[str, float] = {
    "i": 0.02,
    "F_B": 10.0,
    "M_bend": 5.0,
    "acc_y": 0.5,
    "v_vcl": 0.05,
    "u_conv": 0.1,
    "p_cyl": 500.0,
    "alpha": 1e-5,
    "omega": 1e-3,
    "phi": 1e-6,
    "bend": 1e-6,
    "y": 1e-6,
    "q": 1e-7,
    "qd": 1e-4,
}
"""One-sigma noise (SI) by signal family (the output name up to its first ``_`` suffix)."""


def default_noise(name: str) -> float:
    """Default noise standard deviation (SI) of the output ``name``."""
    if name in DEFAULT_NOISE:
        return DEFAULT_NOISE[name]
    for prefix in sorted(DEFAULT_NOISE, key=len, reverse=True):
        if name.startswith(prefix + "_"):
            return DEFAULT_NOISE[prefix]
    raise ModelError(f"no default noise level for signal {name!r}; give noise_std explicitly")


def _p(model: SymbolicModel, name: str) -> ca.SX:
    names = list(PARAM_NAMES)
    if name not in names:
        raise ModelError(f"model {model.name!r} has no parameter {name!r} for its sensors")
    return model.p[names.index(name)]


def add_sensor_outputs(model: SymbolicModel) -> SymbolicModel:
    """Return ``model`` with the sensor outputs ``M_bend*``, ``acc_y*`` and ``v_vcl``.

    Lever models: needs states ``alpha[_m]`` and ``omega[_m]`` per magnet and the
    parameters ``C_rot``, ``c_rot0``, ``l`` and ``v``. Frame family (a
    :class:`~plant.model_info.FrameInfo`): ``acc_y_<m>`` at the magnet centres from the
    point maps; its strain-gauge signals are the base outputs ``bend_*`` (deflection
    proxies, m). The result is cached per model; states, inputs and the right-hand side
    are unchanged.
    """
    return _add_sensor_outputs(model)


def _frame_sensor_outputs(model: SymbolicModel, outputs: dict, units: dict) -> None:
    """Sensor outputs of the ``four-magnet`` frame family (plant/frame/model.py).

    The base outputs already hold the stop forces ``F_B_A``, ``F_B_C``, the loop currents
    ``i_<loop>`` and the member bending proxies ``bend_*`` (lateral midpoint deflection
    from the chord, m); strain gauges on the rods/beams are represented by these
    deflections (a bending moment would need EI times curvature of the reduced shape).
    Added: ``acc_y_<m>`` (m/s^2), lateral acceleration of each magnet centre from the
    point map and the modal accelerations.
    """
    fi = frame_info(model)
    nq, T = fi.n_q, fi.maps
    qdd = model.xdot[nq:2 * nq]
    for j in model.magnet_names:
        outputs[f"acc_y_{j}"] = ca.mtimes(ca.DM(T[f"{j}_c"][1]).T, qdd)
        units[f"acc_y_{j}"] = "m/s^2"


@lru_cache(maxsize=64)
def _add_sensor_outputs(model: SymbolicModel) -> SymbolicModel:
    if "v_vcl" in model.outputs:
        return model
    if is_frame(model):
        return _finish(model, _frame_sensor_outputs)
    return _finish(model, _lever_sensor_outputs)


def _lever_sensor_outputs(model: SymbolicModel, outputs: dict, units: dict) -> None:
    c_rot = _p(model, "C_rot") * _p(model, "c_rot0")
    l = _p(model, "l")
    names = model.state_names
    for sfx in model.magnet_names or ("",):
        a_name = f"alpha_{sfx}" if sfx else "alpha"
        w_name = f"omega_{sfx}" if sfx else "omega"
        if a_name not in names or w_name not in names:
            raise ModelError(f"model {model.name!r} has no states {a_name!r}, {w_name!r}")
        alpha = model.x[names.index(a_name)]
        omegadot = model.xdot[names.index(w_name)]
        mb = f"M_bend_{sfx}" if sfx else "M_bend"
        ac = f"acc_y_{sfx}" if sfx else "acc_y"
        outputs[mb] = c_rot * alpha
        units[mb] = "N m"
        outputs[ac] = l * omegadot
        units[ac] = "m/s^2"


def _finish(model: SymbolicModel, family_outputs) -> SymbolicModel:
    outputs = dict(model.outputs)
    units = dict(model.units)
    names = model.state_names
    family_outputs(model, outputs, units)
    outputs["v_vcl"] = _p(model, "v")
    units["v_vcl"] = "m/s"
    # Every state is also an output of the same name, so a controller may measure states
    # and outputs together (state feedback scheduled on the measured speed).
    for k, nm in enumerate(names):
        if nm not in outputs:
            outputs[nm] = model.x[k]
    return SymbolicModel(
        name=model.name, x=model.x, u=model.u, p=model.p, xdot=model.xdot,
        outputs=outputs, state_names=model.state_names, input_names=model.input_names,
        units=units, guess=model.guess, magnet_states=model.magnet_states,
        magnet_names=model.magnet_names, info=model.info.with_(sensors=True),
    )


@dataclass(frozen=True)
class Sensor:
    """One measured signal.

    Attributes
    ----------
    name : str
        Model output (or state) measured.
    noise_std : float
        Standard deviation of additive white Gaussian noise (SI units of the signal).
    sample_time : float or None
        Sample time (s); the value is held between samples. None: a new sample at every
        call (the controller's own sample time then applies).
    resolution : float or None
        Quantisation step (SI); None for none.
    bias : float
        Constant offset (SI).
    """

    name: str
    noise_std: float = 0.0
    sample_time: float | None = None
    resolution: float | None = None
    bias: float = 0.0

    def __post_init__(self) -> None:
        if not np.isfinite(self.noise_std) or self.noise_std < 0:
            raise ParameterError(
                f"sensor {self.name!r}: noise_std = {self.noise_std!r} must be >= 0"
            )
        if self.sample_time is not None and not self.sample_time > 0:
            raise ParameterError(
                f"sensor {self.name!r}: sample_time = {self.sample_time!r} must be > 0 s"
            )
        if self.resolution is not None and not self.resolution > 0:
            raise ParameterError(
                f"sensor {self.name!r}: resolution = {self.resolution!r} must be > 0"
            )


class SensorSet:
    """A set of sensors producing a measurement vector from true signal values.

    Parameters
    ----------
    sensors : sequence of Sensor or str
        The sensors, in measurement order; a plain name gets the default noise
        (:func:`default_noise`) and no sampling or quantisation.
    seed : int
        Seed of the noise generator; :meth:`reset` restarts the same noise sequence.
    noise_scale : float
        Factor on every noise level (0 for noise-free measurements).
    """

    def __init__(self, sensors: Sequence[Sensor | str], seed: int = 0,
                 noise_scale: float = 1.0) -> None:
        self.sensors = tuple(
            s if isinstance(s, Sensor) else Sensor(s, default_noise(s)) for s in sensors
        )
        if not self.sensors:
            raise ParameterError("a SensorSet needs at least one sensor")
        self.seed = int(seed)
        self.noise_scale = float(noise_scale)
        self.reset()

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the measured signals, in order."""
        return tuple(s.name for s in self.sensors)

    @property
    def noise_std(self) -> np.ndarray:
        """Noise standard deviations (SI) after ``noise_scale``."""
        return self.noise_scale * np.array([s.noise_std for s in self.sensors])

    def reset(self) -> None:
        """Restart the noise sequence and forget held samples."""
        self._rng = np.random.default_rng(self.seed)
        self._held = np.full(len(self.sensors), np.nan)
        self._t_next = np.full(len(self.sensors), -np.inf)

    def measure(self, t: float, y_true: np.ndarray) -> np.ndarray:
        """Measurements at time ``t`` (s) of the true values ``y_true`` (sensor order)."""
        y_true = np.asarray(y_true, dtype=float)
        if y_true.shape != (len(self.sensors),):
            raise ModelError(
                f"SensorSet.measure expected {len(self.sensors)} values "
                f"({', '.join(self.names)}), got shape {y_true.shape}"
            )
        noise = self._rng.standard_normal(len(self.sensors)) * self.noise_std
        out = np.empty(len(self.sensors))
        for k, s in enumerate(self.sensors):
            if s.sample_time is not None and t < self._t_next[k] - 1e-12:
                out[k] = self._held[k]
                continue
            value = y_true[k] + s.bias + noise[k]
            if s.resolution is not None:
                value = s.resolution * np.round(value / s.resolution)
            self._held[k] = value
            if s.sample_time is not None:
                self._t_next[k] = (np.floor(t / s.sample_time + 1e-9) + 1) * s.sample_time
            out[k] = value
        return out


class MeasuredController:
    """A controller that sees sensor measurements instead of the true outputs.

    Implements the controller protocol (plant/control_protocol.py): its
    ``measurements`` and ``sample_time`` are those of the wrapped controller, and each
    call passes the measured values through ``sensors`` first. The sensors must measure
    the controller's signals in the same order.

    Parameters
    ----------
    controller : Controller
        Wrapped controller.
    sensors : SensorSet or Mapping of str to float
        The sensor layer, or noise levels by name (missing names get the defaults).
    seed : int
        Noise seed when ``sensors`` is a mapping.
    """

    def __init__(self, controller, sensors: SensorSet | Mapping[str, float] | None = None,
                 seed: int = 0) -> None:
        names = tuple(controller.measurements)
        if sensors is None or isinstance(sensors, Mapping):
            levels = dict(sensors or {})
            sensors = SensorSet(
                [Sensor(n, levels.get(n, default_noise(n))) for n in names], seed=seed
            )
        if sensors.names != names:
            raise ModelError(
                f"sensors measure {sensors.names}, the controller expects {names}"
            )
        self.controller = controller
        self.sensors = sensors
        self.measurements = names
        self.sample_time = controller.sample_time

    def reset(self) -> None:
        """Reset the controller and the sensor noise sequence."""
        self.controller.reset()
        self.sensors.reset()

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """Measure ``y`` and pass it to the wrapped controller."""
        return self.controller(t, self.sensors.measure(t, y))

    def __getattr__(self, name):
        # Delegate metadata (design, names ...) to the wrapped controller.
        if name in ("controller", "sensors"):
            raise AttributeError(name)
        return getattr(self.controller, name)
