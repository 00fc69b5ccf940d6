"""Kalman filter and LQG output feedback with realistic sensors.

The steady-state Kalman gain comes from python-control (:func:`control.dlqe`) on the
zero-order-hold discretisation of the linearised actuated plant; the filter that runs
in simulation is a filterpy :class:`filterpy.kalman.KalmanFilter` initialised with the
steady-state (a priori) covariance of the same Riccati equation, so its gain equals the
steady-state gain from the first sample on. LQG = this filter + an LQR state feedback
(controllers/lqr.py) on the estimate (separation principle):

    at t_k:  x^-  predicted estimate (deviation from x_op)
             x^   = x^- + M (y_k - y_op - C x^- - D (u_{k-1} - u_op))     (filterpy update)
             u_k  = u_op - K x^                                          (controlled inputs)
             x^-  = Ad x^ + Bd (u_k - u_op)                              (filterpy predict)

Noise model (documented rule, overridable): measurement noise covariance
Rn = diag(sigma_j^2) from the sensor noise levels (plant/sensors.py defaults); process
noise with G = I and Qn = diag((q x_scale_i)^2 Ts), a random walk that moves each state by
q times its Bryson scale (controllers/lqr.py, rel = 1) in one second; default q = 1.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
from filterpy.kalman import KalmanFilter

from controllers.errors import DesignError
from controllers.linear_plant import LinearPlant, as_array, resolve_inputs
from controllers.lqr import (
    bryson_weights,
    closed_loop_eigenvalues,
    design_lqr,
    discretize,
    riccati_residual,
)
from plant.model_info import is_frame
from plant.sensors import default_noise

__all__ = [
    "KalmanDesign",
    "LQGController",
    "default_measurements",
    "design_kalman",
    "design_lqg",
]


def default_measurements(plant: LinearPlant) -> tuple[str, ...]:
    """Realistic sensors: every coil (loop) current and the stop force of every magnet
    (``i`` + ``F_B`` on the single model; ``i_AB`` + ``F_B_A``, ``F_B_B`` on the series
    double model: the total F_B alone does not see the asymmetric mode). On the
    ``four-magnet`` frame also the bending proxies ``bend_*`` (strain gauges) and the
    magnet accelerations ``acc_y_*``: ``i_AD, i_BC, F_B_A, F_B_C, bend_rod_front,
    bend_rod_rear, bend_beam_L, bend_beam_R, acc_y_A … acc_y_D``."""
    names = plant.output_names
    cur = [n for n in names if n == "i" or (n.startswith("i_") and n[2:].isalpha())]
    per = [n for n in names if n.startswith("F_B_") and n[4:].isalpha()]
    extra: list[str] = []
    if is_frame(plant.model):
        # frame: + strain-gauge proxies on the rods/beams and magnet accelerometers
        extra = [n for n in names if n.startswith("bend_")]
        extra += [n for n in names if n.startswith("acc_y_")]
    return (*cur, *(per or ["F_B"]), *extra)


@dataclass(frozen=True)
class KalmanDesign:
    """A discrete steady-state Kalman filter design.

    Attributes
    ----------
    measurements : tuple of str
        Measured outputs, in order.
    sample_time : float
        Sample time (s).
    F, B : numpy.ndarray
        ZOH-discretised dynamics (n_x x n_x) and input matrix (all model inputs).
    H, D : numpy.ndarray
        Output and feedthrough matrices of the measured outputs.
    Qn, Rn : numpy.ndarray
        Process and measurement noise covariances (per sample).
    L : numpy.ndarray
        Predictor gain of python-control's dlqe (x[n+1] = A x + B u + L (y - C x)).
    M : numpy.ndarray
        Filter (update) gain P H^T (H P H^T + Rn)^-1; L = F M.
    P : numpy.ndarray
        Steady-state a priori error covariance.
    E : numpy.ndarray
        Estimator eigenvalues eig(F - L H) (z-plane).
    y_op : numpy.ndarray
        Measured outputs at the operating point.
    """

    measurements: tuple[str, ...]
    sample_time: float
    F: np.ndarray
    B: np.ndarray
    H: np.ndarray
    D: np.ndarray
    Qn: np.ndarray
    Rn: np.ndarray
    L: np.ndarray
    M: np.ndarray
    P: np.ndarray
    E: np.ndarray
    y_op: np.ndarray


def design_kalman(
    plant: LinearPlant,
    measurements: Sequence[str],
    sample_time: float = 1e-3,
    *,
    sensor_noise: Mapping[str, float] | None = None,
    q: float = 1.0,
    Qn=None,
    Rn=None,
) -> KalmanDesign:
    """Steady-state Kalman filter for ``measurements`` at ``plant``'s operating point.

    Parameters
    ----------
    plant : LinearPlant
        Linearised actuated plant.
    measurements : sequence of str
        Measured outputs (e.g. ``("i", "F_B")``).
    sample_time : float
        Filter sample time (s).
    sensor_noise : mapping, optional
        Noise standard deviation by output name (SI); default plant.sensors levels.
    q : float
        Process-noise level of the default rule (see module docstring).
    Qn, Rn : array, optional
        Explicit covariances (override the rule).

    Raises
    ------
    DesignError
        Unknown measurement, wrong covariance shapes, or an undetectable plant.
    """
    measurements = tuple(measurements)
    names = plant.output_names
    bad = [m for m in measurements if m not in names]
    if bad or not measurements:
        raise DesignError(
            f"measurement(s) {bad or '[]'} are not outputs of model {plant.model.name!r}; "
            f"available: {', '.join(names)}"
        )
    idx = [names.index(m) for m in measurements]
    A = np.asarray(plant.sys.A)
    Bc = np.asarray(plant.sys.B)
    C = np.asarray(plant.sys.C)[idx]
    D = np.asarray(plant.sys.D)[idx]
    n, p = A.shape[0], len(idx)
    F, B = discretize(A, Bc, sample_time)
    noise = dict(sensor_noise or {})
    sig = np.array([noise.get(m, default_noise(m)) for m in measurements], dtype=float)
    if Rn is None:
        if np.any(sig <= 0):
            raise DesignError("sensor noise levels must be > 0 for a Kalman design")
        Rn = np.diag(sig**2)
    Rn = as_array(Rn, (p, p), "Rn")
    if Qn is None:
        if not q > 0:
            raise DesignError(f"process-noise level q = {q!r} must be > 0")
        scale = bryson_weights(plant, resolve_inputs(plant, plant.input_names[:1]), 1.0)
        xs = np.array([scale.state_scale[s] for s in plant.state_names])
        Qn = np.diag((q * xs) ** 2 * sample_time)
    Qn = as_array(Qn, (n, n), "Qn")
    try:
        L, P, E = control.dlqe(F, np.eye(n), C, Qn, Rn, method="scipy")  # as lqr.py
    except Exception as exc:
        raise DesignError(
            f"no stabilising Kalman gain for measurements {measurements} ({exc}); an "
            "unstable mode is not observable from them"
        ) from exc
    L, P, E = np.asarray(L), np.asarray(P), np.asarray(E)
    if not np.all(np.abs(E) < 1.0):
        raise DesignError(
            f"the estimator is not stable (max |z| = {np.abs(E).max():.4g}): the plant "
            f"is not detectable from {measurements}"
        )
    M = P @ C.T @ np.linalg.inv(C @ P @ C.T + Rn)
    y_op = np.array([plant.op.outputs[m] for m in measurements])
    return KalmanDesign(measurements, float(sample_time), F, B, C, D, Qn, Rn, L, M, P, E,
                        y_op)


class LQGController:
    """Kalman filter (filterpy) + state feedback on the estimate.

    Implements the controller protocol (plant/control_protocol.py): ``measurements`` are
    the sensor outputs of the Kalman design, ``sample_time`` its sample time.

    Parameters
    ----------
    K : array (n_c x n_x)
        State-feedback gains on the estimated deviation.
    x_op, u_op : array
        Operating point (states, all inputs).
    controlled : sequence of int
        Indices of the controlled inputs.
    input_names : sequence of str
        Names of all model inputs.
    kalman : KalmanDesign
        The filter.
    x0_hat : array, optional
        Initial estimate of the state deviation (default 0: the operating point).
    name : str
        Controller name.
    design : dict, optional
        Design metadata, kept as ``design_info`` (``design`` is the classmethod that
        designs one).
    record : bool
        Keep the estimates (``history``: list of (t, x_hat absolute)).
    """

    kind = "lqg"

    def __init__(self, K, x_op, u_op, controlled: Sequence[int], input_names: Sequence[str],
                 kalman: KalmanDesign, x0_hat=None, name: str = "lqg",
                 design: Mapping[str, Any] | None = None, record: bool = False) -> None:
        self.kalman = kalman
        self.measurements = kalman.measurements
        self.sample_time = kalman.sample_time
        self.input_names = tuple(input_names)
        self.controlled = tuple(int(i) for i in controlled)
        n_x = kalman.F.shape[0]
        self.K = as_array(K, (len(self.controlled), n_x), "K")
        self.x_op = as_array(x_op, (n_x,), "x_op")
        self.u_op = as_array(u_op, (len(self.input_names),), "u_op")
        self.x0_hat = np.zeros(n_x) if x0_hat is None else as_array(x0_hat, (n_x,), "x0_hat")
        self.name = name
        self.design_info = dict(design or {})
        self.record = record
        self.reset()

    @classmethod
    def design(cls, plant: LinearPlant, inputs="voltage", measurements=None,
               **kw) -> LQGController:
        """Design an LQG controller on ``plant`` (see :func:`design_lqg`)."""
        return design_lqg(plant, inputs, measurements, **kw)

    def reset(self) -> None:
        """Restart the filter from ``x0_hat`` with the steady-state covariance."""
        kd = self.kalman
        n_x, n_z = kd.F.shape[0], kd.H.shape[0]
        kf = KalmanFilter(dim_x=n_x, dim_z=n_z, dim_u=kd.B.shape[1])
        kf.F = kd.F.copy()
        kf.B = kd.B.copy()
        kf.H = kd.H.copy()
        kf.Q = kd.Qn.copy()
        kf.R = kd.Rn.copy()
        kf.P = kd.P.copy()
        kf.x = self.x0_hat.reshape(-1, 1).copy()
        self.kf = kf
        self.u_prev = self.u_op.copy()
        self.history: list[tuple[float, np.ndarray]] = []

    @property
    def x_hat(self) -> np.ndarray:
        """Current (a priori) estimate of the absolute state."""
        return self.x_op + self.kf.x.ravel()

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """One filter update + feedback + prediction; returns the absolute input."""
        kd = self.kalman
        z = np.asarray(y, dtype=float) - kd.y_op - kd.D @ (self.u_prev - self.u_op)
        self.kf.update(z.reshape(-1, 1))
        xh = self.kf.x.ravel()
        if self.record:
            self.history.append((float(t), self.x_op + xh))
        u = self.u_op.copy()
        u[list(self.controlled)] -= self.K @ xh
        self.kf.predict(u=(u - self.u_op).reshape(-1, 1))
        self.u_prev = u
        return u

    def to_dict(self) -> dict[str, Any]:
        """Exact numeric content (for controllers/export.py)."""
        kd = self.kalman
        return {
            "kind": self.kind, "name": self.name, "K": self.K.tolist(),
            "x_op": self.x_op.tolist(), "u_op": self.u_op.tolist(),
            "controlled": list(self.controlled), "input_names": list(self.input_names),
            "x0_hat": self.x0_hat.tolist(), "sample_time": self.sample_time,
            "measurements": list(self.measurements),
            "kalman": {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                       for k, v in kd.__dict__.items()},
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], design: Mapping[str, Any] | None = None):
        """Rebuild from :meth:`to_dict` output."""
        k = dict(d["kalman"])
        kd = KalmanDesign(
            measurements=tuple(k["measurements"]), sample_time=float(k["sample_time"]),
            **{f: np.asarray(k[f], dtype=float) for f in
               ("F", "B", "H", "D", "Qn", "Rn", "L", "M", "P", "y_op")},
            E=np.asarray(
                [complex(e["re"], e["im"]) if isinstance(e, dict) else e for e in k["E"]]
            ),
        )
        return cls(d["K"], d["x_op"], d["u_op"], d["controlled"], d["input_names"], kd,
                   d["x0_hat"], d["name"], design)


def lqg_loop_margins(kd: KalmanDesign, K: np.ndarray, controlled: Sequence[int],
                     sample_time: float) -> list[dict[str, float]]:
    """Gain and phase margins of the LQG loop (plant + Kalman predictor + LQR gain)
    broken at each controlled plant input, the other loops closed.

    The estimator keeps using the controller's own command, so the broken loop is
    ``x+ = F x - B_o K_o x^ + B_k u_k``, ``x^+ = L H x + (F - B K - L H) x^`` with loop
    output ``K_k x^``; closing ``u_k = -K_k x^`` gives the LQG closed loop. Unlike the
    state-feedback margins of the LQR alone, these include the estimator, so they are
    the margins the implemented controller has. Returns per input ``gm_db``, ``pm_deg``,
    ``w_gm``, ``w_pm`` (rad/s) as :func:`controllers.lqr.loop_margins`, and ``sm``, the
    stability margin min |1 + L(e^{jωT})| = 1/‖S‖∞ (unambiguous also when the open loop
    is unstable, where a negative ``gm_db`` is the factor by which the gain may fall).
    """
    import warnings

    import control

    F, H, L = kd.F, kd.H, kd.L
    Bd = kd.B[:, list(controlled)]
    K = np.atleast_2d(K)
    n = F.shape[0]
    out = []
    for k in range(Bd.shape[1]):
        others = [j for j in range(Bd.shape[1]) if j != k]
        top = np.hstack([F, -Bd[:, others] @ K[others, :] if others else np.zeros((n, n))])
        bot = np.hstack([L @ H, F - Bd @ K - L @ H])
        A = np.vstack([top, bot])
        B = np.vstack([Bd[:, [k]], np.zeros((n, 1))])
        C = np.hstack([np.zeros((1, n)), K[[k], :]])
        sys = control.ss(A, B, C, 0, dt=sample_time)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            gm, pm, sm, wcg, wcp, _ = control.stability_margins(sys)
        out.append({
            "gm_db": float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else float("inf"),
            "pm_deg": float(pm), "w_gm": float(wcg), "w_pm": float(wcp), "sm": float(sm),
        })
    return out


def design_lqg(
    plant: LinearPlant,
    inputs: str | Sequence[str] | None = "voltage",
    measurements: Sequence[str] | None = None,
    sample_time: float = 1e-3,
    *,
    sensor_noise: Mapping[str, float] | None = None,
    q: float = 1.0,
    rel: float = 10.0,
    Q=None,
    R=None,
    name: str | None = None,
) -> LQGController:
    """LQG: discrete LQR (controllers/lqr.py) + steady-state Kalman filter.

    Parameters are those of :func:`controllers.lqr.design_lqr` and
    :func:`design_kalman`; the default measures the coil current(s) and the stop
    force(s) only (:func:`default_measurements`).
    """
    if measurements is None:
        measurements = default_measurements(plant)
    sf = design_lqr(plant, inputs, sample_time=sample_time, Q=Q, R=R, rel=rel)
    kd = design_kalman(plant, measurements, sample_time, sensor_noise=sensor_noise, q=q)
    controlled = list(sf.controlled)
    Bd = kd.B[:, controlled]
    # Closed loop of plant + estimator (separation: LQR poles and estimator poles).
    n = kd.F.shape[0]
    top = np.hstack([kd.F, -Bd @ sf.K])
    bot = np.hstack([kd.L @ kd.H, kd.F - Bd @ sf.K - kd.L @ kd.H])
    Acl = np.vstack([top, bot])
    E_cl = np.log(np.linalg.eigvals(Acl).astype(complex)) / sample_time
    E_cl = E_cl[np.argsort(-E_cl.real)]
    design = dict(sf.design_info)
    inputs_c = [plant.input_names[i] for i in controlled]
    design.update(
        type="lqg",
        state_feedback_margins=design.get("margins", {}),
        margins=dict(zip(inputs_c, lqg_loop_margins(kd, sf.K, controlled, sample_time),
                         strict=True)),
        measurements=list(kd.measurements),
        L=kd.L, M=kd.M, Qn=kd.Qn, Rn=kd.Rn, q=q,
        sensor_noise=dict(zip(kd.measurements, np.sqrt(np.diag(kd.Rn)).tolist(),
                              strict=True)),
        estimator_eigenvalues=np.log(kd.E.astype(complex)) / sample_time,
        estimator_riccati_residual=riccati_residual(kd.F.T, kd.H.T, kd.Qn, kd.Rn, kd.P,
                                                    True),
        closed_loop_eigenvalues=E_cl,
        state_feedback_eigenvalues=closed_loop_eigenvalues(kd.F, Bd, sf.K, sample_time),
        n_closed_loop_states=2 * n,
    )
    return LQGController(sf.K, plant.op.x, plant.op.u, controlled, plant.input_names, kd,
                         None, name or sf.name.replace("lqr", "lqg", 1),
                         design)
