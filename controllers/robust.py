"""Robust controllers over an operating envelope: multi-model state feedback.

A fixed-gain LQR is designed at one operating point (20 km/h, mean mu, e_z = 0.47 mm on
the frame) and can lose stability elsewhere in the envelope (docs/control.md: the
pressure LQR on the flexible frame at high mu, e_z >= 0.6 mm, 5 km/h). Two remedies:

**Multi-model (scenario) state feedback** (:func:`design_multimodel`). One static gain K
for the linearisations (A_i, B_i) at every grid point i of the envelope (ZOH, sample
time T). Starting from the nominal LQR gain K0, K minimises

    || (K - K0) ./ S ||_F^2 / n  +  w * max(0, s_beta(K) + margin)^2

where S = u_scale x_scale^T holds the Bryson scales (so the change is measured in the
units the LQR weights use) and s_beta is the soft maximum (log-sum-exp, sharpness beta)
of Re(log z_ij / T) over the closed-loop eigenvalues z_ij of all grid points. The
gradient is exact: for a simple eigenvalue z of A_d - B_d K with right and left
eigenvectors v, w, dz/dK = -(B_d^T conj(w)) v^T / (w^H v). So K is the *smallest change*
of the LQR (in Bryson units) that stabilises every grid point with the margin; a small
change keeps the actuator effort of the LQR. Solved by L-BFGS-B (scipy) over an active
set (the points within ``active_band`` of the worst), re-checked on the whole grid.

The H-infinity state feedback over the same grid is :mod:`controllers.hinf`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg as sla
import scipy.optimize as so

from controllers.errors import DesignError
from controllers.linear_plant import LinearPlant
from controllers.lqr import StateFeedback, discretize
from controllers.scheduling import plants_along_speed
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel

__all__ = [
    "GridPlant",
    "design_multimodel",
    "envelope_abscissa",
    "envelope_plants",
    "linear_effort",
]


@dataclass
class GridPlant:
    """One envelope grid point: its labels and the discretised linearisation.

    Attributes
    ----------
    speed_kmh : float
        Speed (km/h).
    mu_level : str
        Friction characteristic.
    e_z_mm : float or None
        Pick-up welding offset (mm; frame only).
    plant : LinearPlant
        Linearised actuated plant.
    Ad, Bd : numpy.ndarray
        ZOH discretisation (all inputs).
    """

    speed_kmh: float
    mu_level: str
    e_z_mm: float | None
    plant: LinearPlant
    Ad: np.ndarray
    Bd: np.ndarray

    @property
    def label(self) -> str:
        ez = "" if self.e_z_mm is None else f", e_z {self.e_z_mm:g} mm"
        return f"{self.speed_kmh:g} km/h, {self.mu_level}{ez}"


def envelope_plants(model: SymbolicModel, params: BrakeParams, speeds_kmh: Sequence[float],
                    mu_levels: Sequence[str] = ("high", "mean", "low"),
                    e_z_mm: Sequence[float] | None = None, sample_time: float = 1e-3,
                    progress: Callable[[int, int], None] | None = None) -> list[GridPlant]:
    """Linearise an actuated model at every grid point (speed x mu level [x e_z]).

    Along :func:`controllers.scheduling.plants_along_speed`: the friction follows mu(v) of
    the level, the fit law gets v_eps >= 0.05 m/s, and on the frame the steady state is
    continued along the speeds (lowest first) for each (level, e_z).
    """
    ez_list: list[float | None] = list(e_z_mm) if e_z_mm is not None else [None]
    speeds = sorted(float(v) for v in speeds_kmh)
    out, k, total = [], 0, len(mu_levels) * len(ez_list) * len(speeds)
    for mu in mu_levels:
        for ez in ez_list:
            base = params if ez is None else params.replace(e_z=float(ez) * 1e-3)
            for v, lp in plants_along_speed(model, base, speeds, mu):
                Ad, Bd = discretize(np.asarray(lp.sys.A), np.asarray(lp.sys.B), sample_time)
                out.append(GridPlant(v, mu, ez, lp, Ad, Bd))
                k += 1
                if progress:
                    progress(k, total)
    return out


def _abscissa(K: np.ndarray, g: GridPlant, ctl: Sequence[int], T: float,
              left: bool = False):
    Acl = g.Ad - g.Bd[:, list(ctl)] @ K
    if left:
        z, W, V = sla.eig(Acl, left=True, right=True)
    else:
        z = np.linalg.eigvals(Acl)
        W = V = None
    z = z.astype(complex)
    z = np.where(np.abs(z) < 1e-300, 1e-300, z)
    return np.log(np.abs(z)) / T, z, W, V


def envelope_abscissa(K: np.ndarray, grid: Sequence[GridPlant], controlled: Sequence[int],
                      sample_time: float) -> np.ndarray:
    """Closed-loop max Re lambda (1/s, s-plane) of u = -K dx at every grid point."""
    return np.array([_abscissa(K, g, controlled, sample_time)[0].max() for g in grid])


def _soft(values: np.ndarray, beta: float) -> tuple[float, np.ndarray]:
    top = float(values.max())
    w = np.exp(beta * (values - top))
    tot = float(w.sum())
    return top + math.log(tot) / beta, w / tot


def _scales(ctrl: StateFeedback, n: int, m: int) -> np.ndarray:
    info = ctrl.design_info
    xs, us = info.get("state_scale"), info.get("input_scale")
    names_x = ctrl.measurements
    names_u = [ctrl.input_names[i] for i in ctrl.controlled]
    sx = np.array([float(xs[k]) if isinstance(xs, dict) and k in xs else 1.0 for k in names_x])
    su = np.array([float(us[k]) if isinstance(us, dict) and k in us else 1.0 for k in names_u])
    sx = np.where(sx > 0, sx, 1.0)
    return np.outer(su, 1.0 / sx)  # gain units: input per state


def design_multimodel(nominal: StateFeedback, grid: Sequence[GridPlant], *,
                      margin: float = 0.3, beta: float = 5.0, weight: float = 1e3,
                      active_band: float = 3.0, max_rounds: int = 6, max_iter: int = 150,
                      name: str | None = None,
                      progress: Callable[[str], None] | None = None) -> StateFeedback:
    """Smallest change of ``nominal``'s gain that stabilises every grid point with margin.

    Parameters
    ----------
    nominal : StateFeedback
        Discrete fixed-gain design (e.g. the pressure LQR at 20 km/h, mean mu); its
        Bryson scales measure the change, its structure (inputs, operating point) is kept.
    grid : sequence of GridPlant
        Envelope grid (:func:`envelope_plants`) with the nominal's sample time.
    margin : float
        Required margin (1/s): max Re lambda <= -margin at every grid point.
    beta : float
        Sharpness of the soft maximum (s).
    weight : float
        Weight of the margin violation against the gain change.
    active_band : float
        Points whose max Re is within this band (1/s) of the worst, and above
        -(design margin) - 0.5 1/s, enter the problem (the others cannot violate the
        margin nearby; every round re-checks the whole grid and adds its new such points
        to the active set, which never shrinks).
    max_rounds, max_iter : int
        Active-set rounds and L-BFGS iterations per round.

    Returns
    -------
    StateFeedback
        Same operating point and inputs as ``nominal``; ``design_info`` holds
        ``type = "multimodel"``, the grid, the margin reached and the gain change.

    Raises
    ------
    DesignError
        If the nominal is continuous or the grid is empty.
    """
    T = nominal.sample_time
    if T is None:
        raise DesignError("design_multimodel needs a discrete nominal design (sample_time)")
    if not grid:
        raise DesignError("design_multimodel needs at least one grid point")
    ctl = nominal.controlled
    K0 = np.asarray(nominal.K, float)
    m, n = K0.shape
    S = _scales(nominal, n, m)
    K = K0.copy()
    target = margin * 1.2 + 0.05  # design a little beyond the required margin

    def objective(theta: np.ndarray, pts: Sequence[GridPlant]):
        Kt = K0 + theta.reshape(m, n) * S
        res, grads, z_all = [], [], []
        for g in pts:
            re, z, W, V = _abscissa(Kt, g, ctl, T, left=True)
            keep = re > re.max() - active_band
            for j in np.flatnonzero(keep):
                res.append(re[j])
                w, v = W[:, j], V[:, j]
                den = np.vdot(w, v)  # w^H v
                dz = -np.outer(g.Bd[:, list(ctl)].T @ w.conj(), v) / den
                grads.append((dz / z[j]).real / T)
                z_all.append(z[j])
        sm, wts = _soft(np.array(res), beta)
        hinge = max(0.0, sm + target)
        dK = np.tensordot(wts, np.array(grads), axes=1)
        f = float(np.sum(theta ** 2)) / theta.size + weight * hinge ** 2
        gth = 2 * theta / theta.size + weight * 2 * hinge * (dK * S).ravel()
        return f, gth

    theta = np.zeros(m * n)
    worst = envelope_abscissa(K, grid, ctl, T)
    active: set[int] = set()
    rounds = 0
    best_theta, best_worst = theta, worst
    for rounds in range(1, max_rounds + 1):
        if best_worst.max() <= -margin:
            break
        top = worst.max()
        # cutting-plane rules: the active set only grows (a point once active stays in
        # the problem, so rounds cannot cycle between two sets of points), every round
        # starts from the best gain so far and a round's gain is kept only if it lowers
        # the worst max Re over the whole grid
        active |= {i for i, r in enumerate(worst) if r > max(top - active_band, -target - 0.5)}
        act = [grid[i] for i in sorted(active)]
        if progress:
            progress(f"round {rounds}: {len(act)} active points, max Re "
                     f"{best_worst.max():+.3f} 1/s")
        r = so.minimize(objective, best_theta, args=(act,), jac=True, method="L-BFGS-B",
                        options={"maxiter": max_iter})
        worst = envelope_abscissa(K0 + r.x.reshape(m, n) * S, grid, ctl, T)
        if worst.max() < best_worst.max():
            best_theta, best_worst = r.x, worst
    theta, worst = best_theta, best_worst
    K = K0 + theta.reshape(m, n) * S
    change = float(np.sqrt(np.mean(theta ** 2)))
    info = dict(nominal.design_info)
    info.update({
        "type": "multimodel", "nominal": nominal.name, "margin_required": margin,
        "max_re_grid": float(worst.max()), "max_re_nominal_grid": float(
            envelope_abscissa(K0, grid, ctl, T).max()),
        "grid": [g.label for g in grid], "rounds": rounds,
        "gain_change_rms_bryson": change,
        "met": bool(worst.max() <= -margin),
    })
    return StateFeedback(K, nominal.x_op, nominal.u_op, ctl, nominal.measurements,
                         nominal.input_names, T, name or f"robust-{nominal.name.split('-')[-1]}",
                         info)


def linear_effort(K: np.ndarray, grid: Sequence[GridPlant], controlled: Sequence[int],
                  sample_time: float, x0: np.ndarray, t_end: float = 2.0,
                  unit_scale: float = 1e-5) -> dict[str, Any]:
    """RMS input of the linear closed loop from ``x0`` at every grid point.

    Parameters
    ----------
    K : array
        Gain (controlled inputs x states).
    grid : sequence of GridPlant
        Grid points.
    controlled : sequence of int
        Controlled input indices.
    sample_time : float
        Sample time (s).
    x0 : array
        Initial state deviation (the same at every point).
    t_end : float
        Length of the response (s).
    unit_scale : float
        Factor from SI input units to the reported unit (1e-5: Pa -> bar).

    Returns
    -------
    dict
        ``rms`` per point (norm over the inputs, reported unit), ``max``, ``mean``,
        ``diverged`` (points whose response grows).
    """
    steps = round(t_end / sample_time)
    rms, div = [], 0
    for g in grid:
        Acl = g.Ad - g.Bd[:, list(controlled)] @ K
        x = np.asarray(x0, float).copy()
        acc = 0.0
        n0 = np.linalg.norm(x)
        for _ in range(steps):
            u = -K @ x
            acc += float(u @ u)
            x = Acl @ x
        rms.append(math.sqrt(acc / steps) * unit_scale)
        if np.linalg.norm(x) > n0:
            div += 1
    r = np.array(rms)
    return {"rms": r.tolist(), "max": float(r.max()), "mean": float(r.mean()),
            "diverged": div}
