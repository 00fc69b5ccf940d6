"""Washout (high-pass) on the measurements of a fixed-gain controller.

A fixed-gain design u = u_op - K (x - x_op) regulates the *whole* deviation from its
design operating point, including the static part. Off the design point the steady
state moves (speed, mu(v), pick-up welding e_z); on the four-magnet frame with the
Bryson frame rule the LQR on the individual pressures designed at 20 km/h asks for
-39 bar per corner at the 43.2 km/h steady state and +19 bar at e_z = 0.8 mm, i.e. it
saturates the valves permanently and loses the cylinders (measured,
experiments/control/frame_compare.py). For active *damping* only the vibration matters:

    y_hp = y - z,   z(k+1) = a z(k) + (1 - a) y(k),   a = exp(-Ts / tau),

and the wrapped controller sees ``y_op + y_hp`` (its own operating-point measurements
plus the high-passed deviation), so static offsets are ignored and the nominal input
stays the static command. z starts at the first measurement (bumpless). The default
corner tau = 50 ms (3.2 Hz) costs 6.6 degrees of phase at the 27.7 Hz asym2 mode and
leaves a lag error of about 0.5 bar-equivalents while mu(v) drifts at 1.6 m/s^2
braking. The linear form (for closed-loop eigenvalues) is in :meth:`Washout.lti`.

Around a gain-scheduled controller (controllers/scheduling.py) the washout passes its
schedule variable (the vehicle speed ``v_vcl``) through unfiltered and takes the
operating point of the current speed, so the law becomes
u = u_op(v) - K(v) y_hp: gains follow the speed, static offsets are still ignored.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from controllers.errors import DesignError

__all__ = ["DEFAULT_TAU", "Washout", "offset_free_measurements"]

DEFAULT_TAU = 0.05
"""Washout time constant (s)."""


def offset_free_measurements(names: Sequence[str], steady_states, rtol: float = 1e-9
                             ) -> tuple[str, ...]:
    """The measurements whose steady value is the same at every given operating point.

    Parameters
    ----------
    names : sequence of str
        Measurement names (columns of ``steady_states``).
    steady_states : array (n_ops, n_names)
        The measurements at two or more steady states (other speeds, mu, e_z).
    rtol : float
        Relative tolerance (to max(1, |value|)) of "the same".

    On the symmetric frame these are the left/right antisymmetric coordinates (zero at
    every steady state), the velocities and the cylinder pressures (the nominal
    command): a washout has no static offset to remove from them.
    """
    X = np.atleast_2d(np.asarray(steady_states, dtype=float))
    if X.shape[0] < 2 or X.shape[1] != len(names):
        raise DesignError(f"steady_states has shape {X.shape}; need >= 2 operating points "
                          f"of {len(names)} measurements")
    same = np.ptp(X, axis=0) <= rtol * np.maximum(1.0, np.abs(X).max(axis=0))
    return tuple(n for n, k in zip(names, same, strict=True) if k)


class Washout:
    """Controller wrapper: high-passed measurements around the design operating point.

    Parameters
    ----------
    controller : Controller
        Sampled controller (``sample_time`` set) to wrap.
    y_op : sequence of float
        Its measurements at its design operating point (order of ``measurements``).
    tau : float
        Washout time constant (s).
    unfiltered : sequence of str
        Measurements fed back without washout (their deviation from ``y_op``): those
        whose steady value is the same at every operating point
        (:func:`offset_free_measurements`), so the washout has nothing to remove there
        and would only hold a start displacement as the reference.
    """

    kind = "washout"

    def __init__(self, controller, y_op: Sequence[float], tau: float = DEFAULT_TAU,
                 unfiltered: Sequence[str] = ()) -> None:
        if controller.sample_time is None:
            raise DesignError("a washout needs a sampled controller (sample_time > 0)")
        if not tau > 0:
            raise DesignError(f"washout time constant tau = {tau!r} s must be > 0")
        self.controller = controller
        self.measurements = tuple(controller.measurements)
        self.y_op = np.asarray(y_op, dtype=float)
        if self.y_op.shape != (len(self.measurements),):
            raise DesignError(f"y_op has shape {self.y_op.shape}; expected "
                              f"({len(self.measurements)},)")
        # a scheduled controller's schedule variables pass unfiltered, and its operating
        # point follows them (ScheduledController.measurement_op)
        self.passthrough = tuple(getattr(controller, "schedule_measurements", ()))
        self.unfiltered = tuple(unfiltered)
        bad = sorted(set(self.unfiltered) - set(self.measurements))
        if bad:
            raise DesignError(f"unfiltered measurements {bad} are not measured by the "
                              "wrapped controller")
        # unfiltered: the measurement itself goes to the wrapped law (its deviation from
        # the design point), as the schedule variables do
        self._raw = np.array([m in self.unfiltered for m in self.measurements], bool)
        self._keep = self._raw | np.array([m in self.passthrough for m in self.measurements],
                                          bool)
        self._op = getattr(controller, "measurement_op", None)
        self.sample_time = controller.sample_time
        self.tau = float(tau)
        self.a = float(np.exp(-self.sample_time / self.tau))
        self.name = f"{getattr(controller, 'name', 'controller')}-hp"
        self.design_info: dict[str, Any] = {**getattr(controller, "design_info", {}),
                                            "washout_tau_s": self.tau}
        self.reset()

    @property
    def input_names(self) -> tuple[str, ...]:
        """All plant inputs (those of the wrapped controller)."""
        return tuple(self.controller.input_names)

    @property
    def controlled(self) -> tuple[int, ...]:
        """Indices of the controlled inputs (those of the wrapped controller)."""
        return tuple(getattr(self.controller, "controlled", ()))

    def to_dict(self) -> dict[str, Any]:
        """Exact numeric content (for controllers/export.py): the wrapped controller's
        own document under ``inner``, ``y_op`` and ``tau``."""
        return {"kind": self.kind, "name": self.name, "tau": self.tau, "a": self.a,
                "y_op": self.y_op.tolist(), "measurements": list(self.measurements),
                "unfiltered": list(self.unfiltered),
                "input_names": list(self.input_names), "sample_time": self.sample_time,
                "controlled": list(self.controlled), "inner": self.controller.to_dict()}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], design: Mapping[str, Any] | None = None, *,
                  inner: Any) -> Washout:
        """Rebuild from :meth:`to_dict` output around ``inner``, the wrapped controller
        already rebuilt from ``d["inner"]`` (:func:`controllers.export.controller_from_dict`
        does both, so this module needs no export dispatch)."""
        if design is not None:
            inner.design_info = {k: v for k, v in design.items() if k != "washout_tau_s"}
        w = cls(inner, d["y_op"], float(d["tau"]), d.get("unfiltered", ()))
        w.name = str(d["name"])
        if design is not None:
            w.design_info = dict(design)
        return w

    def reset(self) -> None:
        """Reset the wrapped controller and the low-pass state."""
        self.controller.reset()
        self._z: np.ndarray | None = None

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """Input for the measurement ``y`` at time ``t``."""
        y = np.asarray(y, dtype=float)
        if self._z is None:
            self._z = y.copy()
        y_op = self.y_op if self._op is None else self._op(y)
        yw = y_op + (y - self._z)
        yw[self._keep] = y[self._keep]
        u = self.controller(t, yw)
        self._z = self.a * self._z + (1.0 - self.a) * y
        return u

    def lti(self, inner: tuple) -> tuple:
        """Discrete linear form from the wrapped controller's ``(Ac, Bc, Cc, Dc)``.

        States [z; xc]: z+ = a z + (1 - a) dy, xc+ = Ac xc + Bc (dy - z),
        du = Cc xc + Dc (dy - z). ``dy`` are the measurements of the wrapped linear form
        (for a scheduled controller its states at the plant's speed, without ``v_vcl``).
        """
        Ac, Bc, Cc, Dc = (np.atleast_2d(np.asarray(m, dtype=float)) for m in inner)
        p = Dc.shape[1]  # the linear form's measurements (no schedule variable)
        raw = self._raw[:p]  # unfiltered measurements: z stays 0
        nc = Ac.shape[0] if Ac.size else 0
        m = Dc.shape[0]
        A = np.zeros((p + nc, p + nc))
        A[:p, :p] = np.diag(np.where(raw, 0.0, self.a))
        B = np.zeros((p + nc, p))
        B[:p] = np.diag(np.where(raw, 0.0, 1.0 - self.a))
        C = np.zeros((m, p + nc))
        C[:, :p] = -Dc
        if nc:
            A[p:, :p] = -Bc
            A[p:, p:] = Ac
            B[p:] = Bc
            C[:, p:] = Cc
        return A, B, C, Dc
