"""Braking scenarios: speed falling to standstill, mu(v), brake on/off, evaluation.

A :class:`Scenario` describes a manoeuvre: a speed profile (constant
deceleration from ``v0`` to standstill, or any user :class:`~plant.schedules.Schedule`),
the friction characteristic (2.3) at level high/mean/low (the model is built with
``friction_law="fit"``, so mu and its slope k_mu follow the instantaneous sliding
speed), brake activation (voltage step at ``t_on``) and deactivation (below ``v_off``,
e.g. 10 km/h as in the field tests, or at ``t_off``), and the regularisation speed
``v_eps`` of |v| near standstill (:func:`plant.friction.speed_magnitude`).

:func:`run_braking` simulates it; the evaluation functions work on any
:class:`~plant.simulate.SimResult` with a scheduled ``v`` (so an active-control
harness can reuse them on closed-loop runs):

- :func:`speed_windows`: RMS and PSD of the brake force over 1 km/h speed windows
  (the analogue of Figs. 2.7-2.9),
- the suite's one metric set :func:`plant.metrics.run_metrics` over the time the brake
  is applied (F_B vibration RMS and peak-to-peak, lost stop contact, F_B,eq (1.19) and
  the braking-force contract, stopping distance, actuator effort, source energy),
- :func:`critical_speed`: where the steady state loses stability along the speed with
  mu and k_mu from the fit (the intersection of Fig. 4.4(e)), from the linearisation,
  and :func:`vibration_onset_speed`, the same read off a simulation (the minimum of the
  vibration envelope, where the quasi-static growth rate Re(lambda) changes sign).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from plant.errors import ModelError, ParameterError
from plant.hopf import find_hopf_points
from plant.metrics import run_metrics, vibration
from plant.model_info import LeverInfo
from plant.models import get_model
from plant.params import BrakeParams
from plant.schedules import Schedule, ramp_to_zero
from plant.simulate import SimResult, Simulator
from plant.symbolic import SymbolicModel
from plant.units import kmh_to_ms, ms_to_kmh

__all__ = [
    "SCENARIO_KINDS",
    "SCENARIO_STARTS",
    "BrakingResult",
    "Scenario",
    "critical_speed",
    "run_braking",
    "scenario_params",
    "speed_windows",
    "vibration_onset_speed",
]


SCENARIO_KINDS = ("constant", "braking")
"""Constant speed, or braking with a prescribed speed profile."""

SCENARIO_STARTS = ("rest", "kick", "limit_cycle", "mode")
"""Initial states: ``rest`` (all states zero, brake off, switched on at ``t_on``;
:func:`run_braking`), ``kick`` (the steady state with ``kick`` added to each magnet's
deflection, alternating in sign), ``limit_cycle`` (on the open-loop limit cycle),
``mode`` (the frame's steady state nudged along a labelled mode by ``kick`` m)."""


@dataclass(frozen=True)
class Scenario:
    """A scenario a brake sees: a stop to (near) standstill or a constant-speed window.

    The one scenario type of the suite (SI units): the braking manoeuvres
    (:func:`run_braking`, ``mtbctl brake``, the study analysis ``braking``), the
    evaluation harness (its catalogue ``controllers.scenarios.SCENARIOS``) and the
    reports use it; :func:`scenario_params` gives the plant parameters of any of them.

    Attributes
    ----------
    name, description : str
        Name and one-line description (catalogue entries).
    kind : {"braking", "constant"}
        Braking with the speed profile (default), or constant speed ``v0``.
    v0 : float or None
        Initial (constant) speed (m/s). Default 60 km/h; None keeps the parameter set's
        ``v`` (constant-speed scenarios at the preset's speed).
    decel : float
        Constant deceleration (m/s^2) when no ``profile`` is given. Default 1.0.
    profile : Schedule or None
        User speed profile v(t) (m/s), replaces v0/decel.
    v_end : float
        Speed at which a braking run ends (m/s), e.g. 3 km/h in the harness (the
        regularised friction law near standstill is not evaluated); 0: the run ends
        ``t_end`` or 0.5 s after standstill/deactivation.
    friction : {"fit", "preset"}
        The friction fit (2.3) at ``mu_level`` (default: mu and its slope follow the
        sliding speed), or the parameter set's own law (e.g. Table 4.1's linear law).
    mu_level : {"high", "mean", "low"}
        Friction characteristic (2.3), Table 2.2.
    start : {"rest", "kick", "limit_cycle", "mode"}
        Initial state (:data:`SCENARIO_STARTS`). Default ``rest``.
    kick : float
        Initial deflection (rad; m along the mode for ``mode``) of the ``kick`` and
        ``mode`` starts.
    t_end : float or None
        End of the simulation (s); constant speed: the duration.
    eval_from : float
        Start of the metric window (s) of the harness.
    design_v : float or None
        Design speed of fixed-gain controllers (m/s; None: the scenario's speed).
    e_z : float or None
        Pick-up welding height (m) of the plant in the run (frame); None keeps the
        parameter set's.
    family : {"lever", "frame"}
        Model family the scenario is written for (``frame``: the flexible frame).
    t_on : float
        Brake activation of a ``rest`` start: source voltage switched on (s).
    v_off : float or None
        Brake deactivation below this speed (m/s), e.g. 10 km/h; None: stays on.
    t_off : float or None
        Brake deactivation time (s); overrides ``v_off``.
    v_eps : float
        Smallest regularisation speed of |v| near standstill (m/s) with the fit.
    u_on : float or None
        Source voltage while active (V); default ``params.u_src``.
    asym_nudge : float
        ``rest`` start: initial opposite deflection of the first two magnets (rad), so
        that the asymmetric mode is excited.
    dt_out : float
        Output interval (s).
    rtol : float
        Relative integration tolerance (of CVODES where it runs).
    integrator : str
        :class:`plant.simulate.Simulator` ``method`` of :func:`run_braking`: ``auto``
        (default; compiled RK4 at 0.1 ms for these non-stiff open-loop runs, CVODES in
        closed loop), ``cvodes``, ``rk4`` ...
    """

    name: str = "custom"
    description: str = ""
    kind: str = "braking"
    v0: float | None = kmh_to_ms(60.0)
    decel: float = 1.0
    profile: Schedule | None = None
    v_end: float = 0.0
    friction: str = "fit"
    mu_level: str = "mean"
    start: str = "rest"
    kick: float = 5e-3
    t_end: float | None = None
    eval_from: float = 0.0
    design_v: float | None = None
    e_z: float | None = None
    family: str = "lever"
    t_on: float = 0.3
    v_off: float | None = kmh_to_ms(10.0)
    t_off: float | None = None
    v_eps: float = 0.05
    u_on: float | None = None
    asym_nudge: float = 1e-4
    dt_out: float = 5e-4
    rtol: float = 1e-7
    integrator: str = "auto"

    def __post_init__(self) -> None:
        for field_name, value, valid in (("kind", self.kind, SCENARIO_KINDS),
                                         ("start", self.start, SCENARIO_STARTS),
                                         ("friction", self.friction, ("fit", "preset")),
                                         ("family", self.family, ("lever", "frame"))):
            if value not in valid:
                raise ParameterError(f"scenario {self.name!r}: {field_name} = {value!r}; "
                                     f"expected one of {', '.join(valid)}")
        if self.kind == "constant" and self.t_end is None:
            raise ParameterError(f"scenario {self.name!r}: a constant-speed scenario needs "
                                 "t_end (its duration, s)")
        if self.kind == "braking" and self.profile is None and not (
                self.v0 is not None and self.v0 > 0 and self.decel > 0):
            raise ParameterError(f"scenario {self.name!r}: braking needs v0 > 0 and "
                                 f"decel > 0 (got v0 = {self.v0!r} m/s, decel = "
                                 f"{self.decel!r} m/s^2) or a profile")

    def initial_speed(self, params: BrakeParams | None = None) -> float:
        """Speed at t = 0 (m/s): the profile's, ``v0``, or the parameter set's."""
        if self.profile is not None:
            return float(self.profile(0.0))
        if self.v0 is not None:
            return float(self.v0)
        if params is None:
            raise ParameterError(f"scenario {self.name!r} takes its speed from the "
                                 "parameter set (v0 = None); pass params")
        return float(params.v)

    def speed_profile(self) -> Schedule:
        """v(t) as a schedule."""
        if self.profile is not None:
            return self.profile
        return ramp_to_zero(self._v0(), self.decel)

    def _v0(self) -> float:
        if self.v0 is None:
            raise ParameterError(f"scenario {self.name!r} has neither v0 nor a speed "
                                 "profile; a speed ramp needs v0")
        return self.v0

    def stop_time(self) -> float:
        """First time the speed profile reaches zero (s), or its last breakpoint."""
        prof = self.speed_profile()
        t = np.linspace(0.0, prof.times[-1], 20_001)
        v = prof(t)
        k = np.nonzero(v <= 0.0)[0]
        return float(t[k[0]]) if k.size else float(prof.times[-1])

    def off_time(self) -> float | None:
        """Deactivation time (s) from ``t_off`` or the first pass below ``v_off``."""
        if self.t_off is not None:
            return self.t_off
        if self.v_off is None:
            return None
        prof = self.speed_profile()
        t_stop = self.stop_time()
        t = np.linspace(self.t_on, max(t_stop, self.t_on + 1e-6), 200_001)
        k = np.nonzero(prof(t) < self.v_off)[0]
        return float(t[k[0]]) if k.size else None

    def end_time(self) -> float:
        """End of the simulation (s): ``t_end``; braking to ``v_end`` > 0: when the
        profile reaches it; else 0.5 s after deactivation or standstill."""
        if self.t_end is not None:
            return self.t_end
        if self.kind == "braking" and self.v_end > 0:
            if self.profile is None:
                return (self._v0() - self.v_end) / self.decel
            prof = self.profile
            t = np.linspace(0.0, prof.times[-1], 200_001)
            k = np.nonzero(prof(t) <= self.v_end)[0]
            return float(t[k[0]]) if k.size else float(prof.times[-1])
        t_off = self.off_time()
        return (t_off if t_off is not None else self.stop_time()) + 0.5


@dataclass
class BrakingResult:
    """A simulated braking manoeuvre with its evaluation."""

    scenario: Scenario
    sim: SimResult
    params: BrakeParams
    t_on: float
    t_off: float | None
    metrics: dict[str, float]
    windows: dict = field(default_factory=dict)
    profile_distance_m: float = float("nan")
    """Distance from activation to standstill on the prescribed speed profile (m): a
    property of the manoeuvre (the speed is prescribed), unlike the metric
    ``stopping_distance_m`` (the distance the run's F_B,eq would give)."""

    def summary(self) -> dict:
        """JSON of ``mtbctl brake``."""
        w = self.windows
        return {
            "model": self.sim.model_name,
            "t_on_s": self.t_on, "t_off_s": self.t_off,
            "profile_distance_m": self.profile_distance_m,
            "metrics": self.metrics,
            "windows": {"v_kmh": w.get("v_kmh", np.array([])).tolist(),
                        "rms_N": w.get("rms", np.array([])).tolist(),
                        "mean_N": w.get("mean", np.array([])).tolist(),
                        "peak_frequency_hz": w.get("peak_frequency_hz",
                                                   np.array([])).tolist()},
        }


def scenario_params(params: BrakeParams, scenario: Scenario) -> BrakeParams:
    """Plant parameters of ``scenario`` at its initial speed.

    The scenario's e_z (if given); with ``friction="fit"`` the friction fit (2.3) at the
    scenario's level and the regularisation speed max(params.v_eps, scenario.v_eps);
    the speed at t = 0 (:meth:`Scenario.initial_speed`).
    """
    if scenario.e_z is not None:
        params = params.replace(e_z=float(scenario.e_z))
    v0 = scenario.initial_speed(params)
    if scenario.friction == "fit":
        # a tabulated mu(v) (friction_law="table") stays; it has no levels
        law = "table" if params.friction_law == "table" else "fit"
        return params.replace(friction_law=law, mu_level=scenario.mu_level,
                              v_eps=max(params.v_eps, scenario.v_eps), v=v0)
    return params.replace(v=v0)


def run_braking(model: str | SymbolicModel, params: BrakeParams, scenario: Scenario,
                controller=None, design: str = "original",
                x0: np.ndarray | None = None, u_nominal: np.ndarray | None = None,
                F_B_demand: float | np.ndarray | None = None) -> BrakingResult:
    """Simulate ``scenario`` with ``model`` (name or a fit-law model) and evaluate it.

    Parameters
    ----------
    model : str or SymbolicModel
        Model name (``single``, ``double-series`` ...) or a model built with the fit law.
    params : BrakeParams
        Base parameters (friction law, level, v and v_eps are set by the scenario).
    scenario : Scenario
        The manoeuvre.
    controller : Controller, optional
        Closed loop (its output replaces the voltage schedule).
    design : str
        Passive design variant for model names.
    x0 : numpy.ndarray, optional
        Initial state (default: all zero, brake off, plus the asymmetric nudge), e.g.
        with an actuated model's cylinder already at its pressure.
    u_nominal : numpy.ndarray, optional
        Nominal inputs while the brake is applied, for the actuator-effort metrics
        (default: the first sample after activation, the scheduled voltage at
        ``u_on``).
    F_B_demand : float or numpy.ndarray, optional
        Demanded mean brake force (N; one value or one per output sample) for the
        contract metrics ``F_B_demand``, ``F_B_eq_ratio`` of
        :func:`plant.metrics.run_metrics`.

    The metrics are :func:`plant.metrics.run_metrics` over the time the brake is
    applied, [t_on, t_off] (or to the end of the run).
    """
    if scenario.kind != "braking" or scenario.start != "rest":
        raise ParameterError(
            f"run_braking simulates a stop with activation from rest (kind='braking', "
            f"start='rest'); scenario {scenario.name!r} has kind={scenario.kind!r}, "
            f"start={scenario.start!r} (run it with controllers.evaluation.evaluate)"
        )
    p = scenario_params(params, scenario)
    m = get_model(model, p, design) if isinstance(model, str) else model
    if m.info.steady_state is not None:
        raise ModelError(
            f"braking scenarios start from rest (all states zero, brake off) and cannot run "
            f"the multi-contact model {m.name!r}: its stops must start closed in the braking "
            "steady state. Use the frame manoeuvre plant.frame.manoeuvre.braking_manoeuvre "
            "(thesis 5.3: activation at 0.5 s from the resting brake, or start in the "
            "steady state) or 'mtbctl designs --braking' (also steady states and modes over "
            "speed)"
        )
    opts = m.info.options if isinstance(m.info, LeverInfo) else None
    if opts is not None and opts.friction_law not in ("fit", "table"):
        raise ParameterError("braking scenarios need a model built with friction_law='fit' "
                             "or 'table' "
                             "(mu follows the speed); pass a model name instead")
    u_on = p.u_src if scenario.u_on is None else scenario.u_on
    t_off = scenario.off_time()
    if t_off is not None and t_off <= scenario.t_on:
        if scenario.t_off is not None:
            raise ParameterError(f"scenario {scenario.name!r}: t_off = {t_off:.4g} s is not "
                                 f"after activation at t_on = {scenario.t_on:.4g} s")
        v_on = float(scenario.speed_profile()(scenario.t_on))
        raise ParameterError(
            f"scenario {scenario.name!r}: the brake would never be on: at the activation "
            f"t_on = {scenario.t_on:.4g} s the speed is {ms_to_kmh(v_on):.4g} km/h, not above "
            f"the deactivation speed v_off = {ms_to_kmh(scenario.v_off or 0.0):.4g} km/h; "
            "start faster, decelerate less, activate earlier or lower v_off")
    times = [min(0.0, scenario.t_on - 1.0), scenario.t_on]
    vals = [0.0, u_on]
    if t_off is not None:
        times.append(t_off)
        vals.append(0.0)
    u_sched = Schedule(tuple(times), tuple(vals))
    # A scheduled input is part of the integrated DAE and would override a controller's
    # command: with a controller its output alone drives the inputs.
    sim = Simulator(m, p, inputs={m.input_names[0]: u_sched} if controller is None else None,
                    param_schedules={"v": scenario.speed_profile()},
                    rtol=scenario.rtol, atol=scenario.rtol * 1e-3, method=scenario.integrator)
    if x0 is not None:
        x0 = np.array(x0, dtype=float)
        if x0.shape != (m.n_states,):
            raise ParameterError(f"x0 has shape {x0.shape}; model {m.name!r} has "
                                 f"{m.n_states} states")
    else:
        x0 = np.zeros(m.n_states)
    if len(m.magnet_states) > 1:
        x0[m.magnet_states[0][0]] += scenario.asym_nudge
        x0[m.magnet_states[1][0]] -= scenario.asym_nudge
    res = sim.run(scenario.end_time(), x0, dt_out=scenario.dt_out, controller=controller)
    if u_nominal is None:
        k_on = int(np.searchsorted(res.t, scenario.t_on + 1e-9))
        u_nominal = np.array(res.u[min(k_on, len(res.t) - 1)], dtype=float)
        if controller is None:
            u_nominal[0] = u_on
    metrics = run_metrics(res, scenario.t_on, t_off, u_nominal=u_nominal,
                          n_magnets=max(1, len(m.magnet_names)), F_B_demand=F_B_demand)
    windows = speed_windows(res, t_start=scenario.t_on, t_end=t_off)
    t_stop = scenario.stop_time()
    tt = np.linspace(scenario.t_on, max(t_stop, scenario.t_on), 20_001)
    dist = float(np.trapezoid(scenario.speed_profile()(tt), tt))
    return BrakingResult(scenario, res, p, scenario.t_on, t_off, metrics, windows, dist)


class TimedRun(Protocol):
    """What :func:`speed_windows` reads of a run: time samples (s) and ``params["v"]``
    (speed samples, m/s), e.g. a :class:`~plant.simulate.SimResult` or a measured run."""

    @property
    def t(self) -> np.ndarray: ...

    @property
    def params(self) -> Mapping[str, Any]: ...

    def __getitem__(self, name: str) -> np.ndarray: ...


def speed_windows(res: TimedRun, signal: str | np.ndarray = "F_B", width_kmh: float = 1.0,
                  t_start: float | None = None, t_end: float | None = None) -> dict:
    """RMS, mean and PSD of ``signal`` over speed windows (Figs. 2.7-2.9 analogue).

    Parameters
    ----------
    res : SimResult
        A run with a scheduled ``v``.
    signal : str or numpy.ndarray
        Column name (default the brake force F_B) or a signal on ``res.t`` (e.g. the
        asymmetric deflection alpha_A - alpha_B of a double model).
    width_kmh : float
        Window width (km/h).
    t_start, t_end : float, optional
        Only samples in this time range (brake active).

    Returns
    -------
    dict
        ``v_kmh`` (window centres), ``rms`` (RMS of the vibration part), ``mean``,
        ``freq_hz`` and ``psd`` (n_windows x n_freq, unit^2/Hz, periodogram with Hann
        window on a common grid), ``peak_frequency_hz``.
    """
    from scipy.signal import periodogram

    if "v" not in res.params:
        raise ParameterError("speed_windows needs a run with a scheduled speed 'v'")
    t, v = res.t, ms_to_kmh(res.params["v"])
    s = res[signal] if isinstance(signal, str) else np.asarray(signal, dtype=float)
    k = np.ones(t.size, dtype=bool)
    if t_start is not None:
        k &= t >= t_start
    if t_end is not None:
        k &= t <= t_end
    vib = vibration(t, s)
    edges = np.arange(np.floor(v[k].min() / width_kmh) * width_kmh,
                      v[k].max() + width_kmh, width_kmh) if k.any() else np.array([])
    fs = 1.0 / float(np.median(np.diff(t)))
    f_grid = np.arange(0.0, 200.0 + 1e-9, 1.0)
    out: dict[str, list] = {"v_kmh": [], "rms": [], "mean": [], "psd": [], "peak_frequency_hz": []}
    for lo, hi in itertools.pairwise(edges):
        w = k & (v >= lo) & (v < hi)
        if w.sum() < 32:
            continue
        f, P = periodogram(s[w] - s[w].mean(), fs=fs, window="hann", detrend="linear")
        Pg = np.interp(f_grid, f, P)
        out["v_kmh"].append(0.5 * (lo + hi))
        out["rms"].append(float(np.sqrt(np.mean(vib[w] ** 2))))
        out["mean"].append(float(s[w].mean()))
        out["psd"].append(Pg)
        out["peak_frequency_hz"].append(float(f[1:][np.argmax(P[1:])]) if f.size > 1
                                        else 0.0)
    res_d: dict[str, Any] = {key: np.asarray(val) for key, val in out.items()}
    res_d["freq_hz"] = f_grid
    res_d["signal"] = signal if isinstance(signal, str) else "custom"
    return res_d


def critical_speed(model: str | SymbolicModel, params: BrakeParams, mu_level: str = "mean",
                   lo_kmh: float = 1.0, hi_kmh: float = 150.0, n_scan: int = 60,
                   design: str = "original") -> dict:
    """Speeds where the steady state changes stability along v (fit (2.3) for mu, k_mu).

    Returns
    -------
    dict
        ``crossings_kmh`` (all Hopf speeds, ascending), ``critical_kmh`` (the highest:
        below it the brake vibrates), ``v_kmh`` and ``max_real_part`` (the scan).
    """
    p = params.replace(friction_law="fit", mu_level=mu_level)
    m = get_model(model, p, design) if isinstance(model, str) else model
    values, re, roots = find_hopf_points(m, p, "v", kmh_to_ms(lo_kmh), kmh_to_ms(hi_kmh),
                                         n_scan)
    cross = sorted(ms_to_kmh(v) for v, _ in roots)
    return {"crossings_kmh": cross, "critical_kmh": cross[-1] if cross else None,
            "v_kmh": ms_to_kmh(values), "max_real_part": re}


def vibration_onset_speed(res: SimResult, t_on: float, t_off: float | None = None,
                          signal: str | np.ndarray = "F_B", width_kmh: float = 1.0) -> float:
    """Speed (km/h) of the minimum of the windowed vibration RMS after activation.

    While the speed falls slowly, the vibration envelope decays where Re(lambda) < 0
    and grows where it is > 0; its minimum marks the crossing, to be compared with
    :func:`critical_speed`.
    """
    w = speed_windows(res, signal, width_kmh, t_start=t_on + 0.5, t_end=t_off)
    if w["rms"].size == 0:
        return float("nan")
    return float(w["v_kmh"][int(np.argmin(w["rms"]))])
