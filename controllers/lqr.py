"""Linear-quadratic regulators (continuous and discrete) on voltage and/or pressure.

The gains come from python-control (:func:`control.lqr`, :func:`control.dlqr`) on the
exact linearisation of the actuated model (controllers/linear_plant.py); the controller
is a state feedback around the operating point,

.. math:: u = u_{op} - K (x - x_{op})

on the controlled inputs (the others stay at their nominal value). A discrete design
(``sample_time`` given) uses the zero-order-hold discretisation of the plant and
minimises :math:`\\sum_k x_k^T Q x_k + u_k^T R u_k`; the simulator holds the output
between samples, exactly the model the design assumed.

Weights: Bryson's rule (:func:`bryson_weights`), Q = diag(1/x_max^2), R = diag(1/u_max^2)
with acceptable deviations taken from the operating point (documented there), or any
Q and R given explicitly.

References
----------
A. E. Bryson, Y.-C. Ho, *Applied Optimal Control*, 1975, sec. 5.4 (weight rule).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import control
import numpy as np

from controllers.errors import DesignError
from controllers.linear_plant import INPUT_ALIASES, LinearPlant, as_array, resolve_inputs
from plant.model_info import frame_info, is_frame

__all__ = [
    "BrysonWeights",
    "LQRResult",
    "StateFeedback",
    "bryson_weights",
    "closed_loop_eigenvalues",
    "design_lqr",
    "discretize",
    "loop_margins",
    "lqr_gains",
    "riccati_residual",
]


class LQRResult(NamedTuple):
    """Result of an LQR design (python-control's convention).

    Attributes
    ----------
    K : numpy.ndarray
        State feedback gains, u = -K x (n_u x n_x).
    S : numpy.ndarray
        Solution of the algebraic Riccati equation (n_x x n_x).
    E : numpy.ndarray
        Closed-loop eigenvalues (continuous: s-plane, discrete: z-plane).
    """

    K: np.ndarray
    S: np.ndarray
    E: np.ndarray


@dataclass(frozen=True)
class BrysonWeights:
    """LQR weights by Bryson's rule and the deviations they came from.

    Attributes
    ----------
    Q, R : numpy.ndarray
        State and input weights.
    state_scale : dict of str to float
        Acceptable deviation of each state (SI).
    input_scale : dict of str to float
        Acceptable deviation of each controlled input (SI).
    """

    Q: np.ndarray
    R: np.ndarray
    state_scale: dict[str, float]
    input_scale: dict[str, float]


def _family(name: str) -> str:
    return re.sub(r"_[A-Z]+$", "", name)


#: Acceptable lateral vibration amplitude of a magnet point (m) in the frame rule of
#: :func:`bryson_weights`, before the factor ``rel`` (rel = 10: 0.1 mm, the amplitude of
#: the asym2 nudge of the braking manoeuvre; the developed limit cycle reaches ~4 mm).
FRAME_Y_SCALE = 1e-5


def _frame_coordinate_scales(plant: LinearPlant, w_osc: float) -> dict[str, float]:
    """Bryson scales of the reduced frame coordinates q_k, qd_k (before ``rel``).

    q_k: the modal amplitude that moves the most sensitive magnet point (centre or
    endpiece, lateral) by :data:`FRAME_Y_SCALE`; qd_k: w_osc times that. Coordinates that
    move no magnet point laterally get 1e6 times the largest of those scales (weight
    ~0: vertical contact and stop coordinates are stiff and stable).
    """
    info = frame_info(plant.model)
    nq, T = info.n_q, info.maps
    pts = [n for n in T if n.endswith("_c") or n[-1] in "12"]
    Y = np.abs(np.vstack([np.asarray(T[n][1]) for n in pts])).max(axis=0)
    s = np.where(Y > 1e-9 * Y.max(), FRAME_Y_SCALE / np.maximum(Y, 1e-300), np.inf)
    s = np.where(np.isfinite(s), s, 1e6 * s[np.isfinite(s)].max())
    names = plant.state_names
    out = {names[k]: float(s[k]) for k in range(nq)}
    out.update({names[nq + k]: float(w_osc * s[k]) for k in range(nq)})
    return out


def _override_scales(scale: dict[str, float], given: Mapping[str, float] | None,
                     option: str, unknown: Callable[[str], str]) -> None:
    """Put the user's entries of ``given`` (each > 0) into ``scale`` in place; an entry
    not in ``scale`` raises DesignError ``<option> names <unknown(name)>``."""
    for n, v in (given or {}).items():
        if n not in scale:
            raise DesignError(f"{option} names {unknown(n)}")
        if not v > 0:
            raise DesignError(f"{option}[{n!r}] = {v!r} must be > 0")
        scale[n] = float(v)


def bryson_weights(
    plant: LinearPlant,
    inputs: Sequence[str],
    rel: float = 10.0,
    state_scale: Mapping[str, float] | None = None,
    input_scale: Mapping[str, float] | None = None,
) -> BrysonWeights:
    """Bryson's rule with acceptable deviations taken from the operating point.

    Acceptable deviation x_max of each state (SI), all multiplied by ``rel`` (default
    10: on Table 4.1 the limit cycle reaches 3.5 |alpha_op|, so deviations of the order
    of the limit cycle are weighted; with rel = 10 the discrete voltage LQR at 1 ms damps
    the limit cycle in about 1.5 s with the command between 47 V and 148 V, inside the
    converter's [0, 180] V; rel = 1 demands -170 ... 340 V and saturates):

    - ``alpha*``: the static frame deflection |alpha_op| (a vibration as large as the
      static deflection is the limit);
    - ``omega*``: omega_osc |alpha_op|, the angular rate of that vibration at the
      frequency omega_osc of the least damped oscillatory mode (largest Re lambda among
      eigenvalues with Im lambda != 0) of the open loop;
    - ``phi*``: the steady flux |phi_op|;
    - ``u_conv[_loop]``, ``u_pade[_loop]``, ``p_cyl[_m]``: the actuator's input range
      below (of the matching ``u_cmd[_loop]`` / ``p_cmd[_m]``);
    - any other state: |x_op| (1 if that is 0);
    - frame family (``four-magnet``): the reduced coordinates ``q_k`` get the modal
      amplitude that moves the most sensitive magnet point laterally by
      :data:`FRAME_Y_SCALE` (1e-5 m, so 0.1 mm with rel = 10), ``qd_k`` omega_osc times
      that (a Bryson rule on the magnets' lateral displacements mapped to the
      coordinates; coordinates without lateral magnet motion are weighted ~0), the
      fluxes and actuator states as above.

    Acceptable deviation of each controlled input: the distance of the nominal input to
    its nearer limit (for u_cmd with 100 V nominal and [0, 180] V: 80 V). Then
    Q = diag(1 / x_max^2), R = diag(1 / u_max^2). ``state_scale`` and ``input_scale``
    override single entries by name.
    """
    if not rel > 0:
        raise DesignError(f"Bryson factor rel = {rel!r} must be > 0")
    x_op = plant.op.x
    lo, hi = plant.limits()
    u_op = plant.op.u
    in_rng: dict[str, float] = {}
    for k, n in enumerate(plant.input_names):
        rng = min(u_op[k] - lo[k], hi[k] - u_op[k])
        in_rng[n] = float(rng if np.isfinite(rng) and rng > 0 else abs(u_op[k]) or 1.0)
    eig = np.linalg.eigvals(plant.sys.A)
    osc = eig[np.abs(eig.imag) > 1e-6]
    w_osc = float(np.abs(osc[np.argmax(osc.real)].imag)) if osc.size else 1.0
    scale: dict[str, float] = {}
    frame_q = _frame_coordinate_scales(plant, w_osc) if is_frame(
        plant.model) else {}
    for k, n in enumerate(plant.state_names):
        fam = _family(n)
        if n in frame_q:
            s = frame_q[n]
        elif fam == "alpha":
            s = abs(x_op[k])
        elif fam == "omega":
            s = w_osc * abs(x_op[plant.state_names.index(n.replace("omega", "alpha"))])
        elif n in ("u_conv", "u_pade") or n.startswith(("u_conv_", "u_pade_")):
            s = in_rng.get("u_cmd" + n[len("u_conv"):], abs(x_op[k]))
        elif n.startswith("p_cyl"):
            s = in_rng.get(n.replace("p_cyl", "p_cmd", 1), abs(x_op[k]))
        else:
            s = abs(x_op[k])
        scale[n] = rel * (s if s > 0 else 1.0)
    _override_scales(scale, state_scale, "state_scale", lambda n: (
        f"unknown state {n!r}; states: {', '.join(plant.state_names)}"))
    u_scale = {n: in_rng[n] for n in inputs}
    _override_scales(u_scale, input_scale, "input_scale", lambda n: (
        f"{n!r}, not a controlled input ({', '.join(inputs)})"))
    Q = np.diag([1.0 / scale[n] ** 2 for n in plant.state_names])
    R = np.diag([1.0 / u_scale[n] ** 2 for n in inputs])
    return BrysonWeights(Q, R, scale, u_scale)


def discretize(A: np.ndarray, B: np.ndarray, sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation (Ad, Bd) of (A, B) at ``sample_time`` (s)."""
    if not sample_time > 0:
        raise DesignError(f"sample_time = {sample_time!r} s must be > 0")
    sysd = control.sample_system(control.ss(A, B, np.eye(A.shape[0]), 0), sample_time, "zoh")
    return np.asarray(sysd.A), np.asarray(sysd.B)


def riccati_residual(A, B, Q, R, S, discrete: bool = False) -> float:
    """Relative residual of the (continuous or discrete) algebraic Riccati equation."""
    if discrete:
        G = R + B.T @ S @ B
        res = A.T @ S @ A - S - A.T @ S @ B @ np.linalg.solve(G, B.T @ S @ A) + Q
    else:
        res = A.T @ S + S @ A - S @ B @ np.linalg.solve(R, B.T @ S) + Q
    scale = max(np.abs(Q).max(), np.abs(A.T @ S).max(), 1e-300)
    return float(np.abs(res).max() / scale)


def lqr_gains(A, B, Q, R, discrete: bool = False,
              sample_time: float | None = None) -> LQRResult:
    """LQR gains from python-control with checked dimensions and stabilisability.

    Raises
    ------
    DesignError
        Wrong dimensions, Q not symmetric positive semidefinite, R not positive
        definite, or no stabilising solution (an unstable mode that the inputs cannot
        reach or the weights do not see).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    m = B.shape[1]
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    R = np.atleast_2d(np.asarray(R, dtype=float))
    if A.shape != (n, n) or Q.shape != (n, n) or R.shape != (m, m):
        raise DesignError(
            f"LQR dimensions do not fit: A {A.shape}, B {B.shape}, Q {Q.shape} (expected "
            f"{(n, n)}), R {R.shape} (expected {(m, m)})"
        )
    if not np.allclose(Q, Q.T) or np.linalg.eigvalsh(0.5 * (Q + Q.T)).min() < -1e-12 * max(
            1.0, np.abs(Q).max()):
        raise DesignError("Q must be symmetric positive semidefinite")
    if not np.allclose(R, R.T) or np.linalg.eigvalsh(0.5 * (R + R.T)).min() <= 0:
        raise DesignError("R must be symmetric positive definite")
    # PBH test on the system scaled by the weights (states with very different SI
    # magnitudes would otherwise make the rank decision meaningless).
    qd = np.sqrt(np.clip(np.diag(Q), 0.0, None))
    T = np.where(qd > 0, qd, 1.0)
    As = (A * T[:, None]) / T[None, :]
    Bs = (B * T[:, None]) / np.sqrt(np.diag(R))[None, :]
    bad = []
    for lam in np.linalg.eigvals(As):
        if abs(lam) >= 1.0 if discrete else lam.real >= 0.0:
            sv = np.linalg.svd(np.hstack([As - lam * np.eye(n), Bs]), compute_uv=False)
            if sv[-1] <= 1e-10 * sv[0]:
                bad.append(lam)
    if bad:
        lam = complex(bad[0])
        if discrete:
            lam = np.log(lam) / sample_time if sample_time else np.log(lam)
        unit = "1/s" if (not discrete or sample_time) else "per sample"
        raise DesignError(
            "the plant is not stabilisable with these inputs: the unstable mode "
            f"lambda = {lam.real:.4g}{lam.imag:+.4g}j {unit} is not controllable "
            "(PBH test); e.g. a common supply voltage or cylinder pressure cannot reach "
            "the asymmetric mode of a double model (use individual cylinders)"
        )
    try:
        # method="scipy": with slycot installed, python-control would switch to SLICOT,
        # whose sg02ad fails on the frame's DARE (docs/envelope.md, H-infinity)
        K, S, E = (control.dlqr if discrete else control.lqr)(A, B, Q, R, method="scipy")
    except Exception as exc:  # python-control raises ValueError / ControlArgument / LinAlgError
        raise DesignError(
            f"no stabilising LQR solution ({exc}); an unstable mode is not controllable by "
            "the chosen inputs or not observed by Q"
        ) from exc
    K, S, E = np.asarray(K), np.asarray(S), np.asarray(E)
    stable = np.all(np.abs(E) < 1.0) if discrete else np.all(E.real < 0)
    if not stable or not np.all(np.isfinite(K)):
        raise DesignError(
            "the LQR closed loop is not stable (max "
            + (f"|z| = {np.abs(E).max():.4g}" if discrete else f"Re = {E.real.max():.4g}")
            + "): the plant is not stabilisable with these inputs and weights"
        )
    return LQRResult(K, S, E)


def closed_loop_eigenvalues(A, B, K, sample_time: float | None = None) -> np.ndarray:
    """Eigenvalues of A - B K, mapped to the s-plane (log z / T) if discrete."""
    E = np.linalg.eigvals(A - B @ K)
    if sample_time:
        E = np.log(E.astype(complex)) / sample_time
    return E[np.argsort(-E.real)]


def loop_margins(A, B, K, sample_time: float | None = None) -> list[dict[str, float]]:
    """Gain and phase margins of the state-feedback loop broken at each input.

    For input k the loop L_k = K_k (sI - A_k)^-1 B_k with the other inputs' feedback
    closed (A_k = A - B_j K_j). Returns per input ``gm_db`` (gain margin in dB, inf for
    an infinite margin), ``pm_deg`` and the crossover frequencies in rad/s.
    """
    import warnings

    out = []
    m = B.shape[1]
    for k in range(m):
        others = [j for j in range(m) if j != k]
        Ak = A - B[:, others] @ K[others, :] if others else A
        L = control.ss(Ak, B[:, [k]], K[[k], :], 0, dt=sample_time or 0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            gm, pm, wcg, wcp = control.margin(L)
        out.append({
            "gm_db": float(20 * np.log10(gm)) if np.isfinite(gm) and gm > 0 else float("inf"),
            "pm_deg": float(pm), "w_gm": float(wcg), "w_pm": float(wcp),
        })
    return out


class StateFeedback:
    """Static state feedback u = u_op - K (x - x_op) on the controlled inputs.

    Implements the controller protocol (plant/control_protocol.py). ``measurements``
    are the model states (the actuated models expose every state as an output too).

    Parameters
    ----------
    K : array (n_c x n_x)
        Gains on the deviation of the measured states.
    x_op : array (n_x,)
        Operating-point state.
    u_op : array (n_u,)
        Operating-point input (all model inputs).
    controlled : sequence of int
        Indices of the controlled inputs in the model's input vector.
    measurements : sequence of str
        Names of the measured states.
    input_names : sequence of str
        Names of all model inputs.
    sample_time : float or None
        Sample time (s) or None (continuous law).
    name : str
        Controller name.
    design : dict, optional
        Design metadata, kept as ``design_info`` (``design`` is the classmethod that
        designs one) (weights, eigenvalues, plant ...), carried into exports.
    """

    kind = "state_feedback"

    def __init__(self, K, x_op, u_op, controlled: Sequence[int], measurements: Sequence[str],
                 input_names: Sequence[str], sample_time: float | None = None,
                 name: str = "lqr", design: Mapping[str, Any] | None = None) -> None:
        self.measurements = tuple(measurements)
        self.input_names = tuple(input_names)
        self.controlled = tuple(int(i) for i in controlled)
        n_x, n_c = len(self.measurements), len(self.controlled)
        self.K = as_array(K, (n_c, n_x), "K")
        self.x_op = as_array(x_op, (n_x,), "x_op")
        self.u_op = as_array(u_op, (len(self.input_names),), "u_op")
        self.sample_time = None if sample_time is None else float(sample_time)
        self.name = name
        self.design_info = dict(design or {})

    @classmethod
    def design(cls, plant: LinearPlant, inputs="voltage", **kw) -> StateFeedback:
        """Design an LQR on ``plant`` (see :func:`design_lqr`)."""
        return design_lqr(plant, inputs, **kw)

    def reset(self) -> None:
        """Static law: nothing to reset."""

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """Absolute input for measured states ``y``."""
        u = self.u_op.copy()
        u[list(self.controlled)] -= self.K @ (np.asarray(y, dtype=float) - self.x_op)
        return u

    def to_dict(self) -> dict[str, Any]:
        """Exact numeric content (for controllers/export.py)."""
        return {
            "kind": self.kind, "name": self.name, "K": self.K.tolist(),
            "x_op": self.x_op.tolist(), "u_op": self.u_op.tolist(),
            "controlled": list(self.controlled), "measurements": list(self.measurements),
            "input_names": list(self.input_names), "sample_time": self.sample_time,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], design: Mapping[str, Any] | None = None):
        """Rebuild from :meth:`to_dict` output."""
        return cls(d["K"], d["x_op"], d["u_op"], d["controlled"], d["measurements"],
                   d["input_names"], d["sample_time"], d["name"], design)


def design_lqr(
    plant: LinearPlant,
    inputs: str | Sequence[str] | None = "voltage",
    *,
    sample_time: float | None = None,
    Q=None,
    R=None,
    rel: float = 10.0,
    state_scale: Mapping[str, float] | None = None,
    input_scale: Mapping[str, float] | None = None,
    name: str | None = None,
    margins: bool = True,
) -> StateFeedback:
    """Design an LQR state feedback at ``plant``'s operating point.

    Parameters
    ----------
    plant : LinearPlant
        Linearised actuated plant.
    inputs : {"voltage", "pressure", "both"} or sequence of input names
        Controlled inputs.
    sample_time : float, optional
        Sample time (s) for a discrete design (ZOH); None for continuous.
    Q, R : array, optional
        Weights; default Bryson's rule (:func:`bryson_weights` with ``rel``,
        ``state_scale``, ``input_scale``).
    name : str, optional
        Controller name (default ``lqr-<inputs>``).
    margins : bool
        Compute the loop margins (the slowest part of a design).

    Returns
    -------
    StateFeedback
        With ``design`` metadata: ``result`` (LQRResult), Q, R, scales, closed-loop
        eigenvalues (s-plane), Riccati residual, margins.
    """
    alias = inputs if isinstance(inputs, str) and inputs in INPUT_ALIASES else None
    inputs = resolve_inputs(plant, inputs)
    idx = [plant.input_names.index(n) for n in inputs]
    A = np.asarray(plant.sys.A)
    B = np.asarray(plant.sys.B)[:, idx]
    weights = bryson_weights(plant, inputs, rel, state_scale, input_scale)
    n, m = A.shape[0], len(idx)
    Qm = weights.Q if Q is None else as_array(Q, (n, n), "Q")
    Rm = weights.R if R is None else as_array(R, (m, m), "R")
    discrete = sample_time is not None
    if sample_time is not None:
        Ad, Bd = discretize(A, B, sample_time)
        res = lqr_gains(Ad, Bd, Qm, Rm, discrete=True, sample_time=sample_time)
        resid = riccati_residual(Ad, Bd, Qm, Rm, res.S, True)
        E_s = closed_loop_eigenvalues(Ad, Bd, res.K, sample_time)
        margin_list = loop_margins(Ad, Bd, res.K, sample_time) if margins else []
    else:
        res = lqr_gains(A, B, Qm, Rm)
        resid = riccati_residual(A, B, Qm, Rm, res.S)
        E_s = closed_loop_eigenvalues(A, B, res.K)
        margin_list = loop_margins(A, B, res.K) if margins else []
    label = alias or "+".join(inputs)
    design = {
        "type": "lqr",
        "discrete": discrete,
        "controlled_inputs": list(inputs),
        "weights": "given" if Q is not None or R is not None else "bryson",
        "bryson_rel": rel,
        "Q": Qm, "R": Rm,
        "state_scale": weights.state_scale, "input_scale": weights.input_scale,
        "result": res,
        "riccati_residual": resid,
        "closed_loop_eigenvalues": E_s,
        "open_loop_eigenvalues": np.linalg.eigvals(A),
        "margins": dict(zip(inputs, margin_list, strict=False)),
        "plant": plant.meta,
        "operating_point": plant.operating_point_dict(),
        "units": plant.signal_units(),
    }
    return StateFeedback(
        res.K, plant.op.x, plant.op.u, idx, plant.state_names, plant.input_names,
        sample_time, name or f"lqr-{label}", design,
    )
