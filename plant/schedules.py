"""Time schedules of inputs and parameters for simulations.

A :class:`Schedule` is a piecewise-constant (``kind="step"``) or piecewise-linear
(``kind="linear"``) function of time given by a table of breakpoints. It evaluates on
floats and numpy arrays and, written once, also as a casadi expression of the symbolic
time, so the simulator can put it inside the right-hand side of a casadi integrator
(one definition per system, README). Steps are also reported as breakpoints, where the
simulator restarts the integrator instead of stepping over a discontinuity.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from plant.errors import ParameterError

__all__ = ["Schedule", "constant", "ramp_to_zero", "step"]


@dataclass(frozen=True)
class Schedule:
    """A function of time from a breakpoint table.

    Attributes
    ----------
    times : tuple of float
        Breakpoints (s), strictly increasing.
    values : tuple of float
        Values at the breakpoints (SI units). ``kind="step"``: ``values[k]`` holds on
        ``[times[k], times[k+1])`` and ``values[0]`` before ``times[0]``;
        ``kind="linear"``: linear interpolation, constant outside the table.
    kind : {"step", "linear"}
        Interpolation.
    """

    times: tuple[float, ...]
    values: tuple[float, ...]
    kind: str = "step"

    def __post_init__(self) -> None:
        t = np.asarray(self.times, dtype=float)
        if len(self.times) != len(self.values) or len(self.times) == 0:
            raise ParameterError(
                f"schedule needs as many values as times (got {len(self.values)} values "
                f"for {len(self.times)} times, at least one)"
            )
        if np.any(np.diff(t) <= 0) or not np.all(np.isfinite(t)):
            raise ParameterError(f"schedule times must be finite and strictly increasing: "
                                 f"{list(self.times)}")
        if self.kind not in ("step", "linear"):
            raise ParameterError(f"schedule kind {self.kind!r}; expected 'step' or 'linear'")

    def __call__(self, t):
        """Value at time(s) ``t`` (float or array)."""
        tt = np.asarray(t, dtype=float)
        times = np.asarray(self.times)
        vals = np.asarray(self.values)
        if self.kind == "linear":
            out = np.interp(tt, times, vals)
        else:
            idx = np.searchsorted(times, tt, side="right") - 1
            out = vals[np.clip(idx, 0, None)]
        return float(out) if np.ndim(out) == 0 else out

    def expr(self, t: ca.SX) -> ca.SX:
        """The schedule as a casadi expression of the symbolic time ``t``."""
        vals = list(self.values)
        if self.kind == "linear":
            out = ca.SX(vals[0])
            for k in range(len(vals) - 1):
                slope = (vals[k + 1] - vals[k]) / (self.times[k + 1] - self.times[k])
                out = ca.if_else(t >= self.times[k], vals[k] + slope * (t - self.times[k]), out)
            return ca.if_else(t >= self.times[-1], vals[-1], out)
        out = ca.SX(vals[0])
        for k in range(1, len(vals)):
            out = ca.if_else(t >= self.times[k], vals[k], out)
        return out

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Times where the schedule or its slope jumps (integrator restarts)."""
        return self.times[1:] if self.kind == "step" else self.times

    def derivative(self, t):
        """Slope (units/s) at ``t``; zero for step schedules between the steps."""
        if self.kind == "step":
            return np.zeros_like(np.asarray(t, dtype=float))
        times = np.asarray(self.times)
        vals = np.asarray(self.values)
        slopes = np.r_[0.0, np.diff(vals) / np.diff(times), 0.0]
        idx = np.searchsorted(times, np.asarray(t, dtype=float), side="right")
        return slopes[idx]


def constant(value: float) -> Schedule:
    """A constant schedule."""
    return Schedule((0.0,), (float(value),))


def step(t_step: float, before: float, after: float) -> Schedule:
    """A step from ``before`` to ``after`` at ``t_step`` (s), e.g. the thesis' voltage
    step at 0.3 s (Fig. 4.5)."""
    return Schedule((min(0.0, t_step - 1.0), float(t_step)), (float(before), float(after)))


def ramp_to_zero(v0: float, decel: float, t_start: float = 0.0) -> Schedule:
    """Speed profile of a constant deceleration ``decel`` (m/s^2) from ``v0`` (m/s) at
    ``t_start`` (s) to standstill, constant afterwards."""
    if v0 < 0 or decel <= 0:
        raise ParameterError(
            f"ramp_to_zero needs v0 >= 0 and decel > 0 (got v0={v0}, decel={decel})"
        )
    t_stop = t_start + v0 / decel
    if t_start > 0:
        return Schedule((0.0, t_start, t_stop), (v0, v0, 0.0), kind="linear")
    return Schedule((t_start, t_stop), (v0, 0.0), kind="linear")
