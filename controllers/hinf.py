"""H-infinity state feedback over an operating envelope (discrete time).

A fixed-gain LQR designed at one operating point can lose stability elsewhere in the
envelope (docs/envelope.md: the pressure LQR on the flexible frame at high mu,
e_z >= 0.47 mm, 5 km/h). The H-infinity design here keeps the LQR's weights and asks,
in addition, for a bound gamma on the worst-case gain from disturbances ``w`` at the
inputs and along the directions in which the plant moves over the envelope.

Generalised plant (ZOH, sample time T, deviations from the design point)::

    x+ = A x + B1 w + B2 u
    z  = [rho Q^(1/2) x ; R^(1/2) u]

with Q, R the Bryson weights of the nominal LQR, rho <= 1 a performance weight, and two
disturbance channels in B1: (a) at the controlled inputs, in the inputs' Bryson units
(a small gain from there to u is robustness to input multiplicative uncertainty: valve
and converter gains, the pressure-to-force factor), and (b) along the directions in which
the plant moves over the envelope (:func:`uncertainty_directions`: the dominant left
singular vectors of the stacked differences A_i - A_0 of the grid plants, in
Bryson-scaled states, weighted by their singular values). Both are small-gain
arguments (unstructured, hence conservative), so the grid check decides.

Full-information Riccati solution: X solves the DARE with B = [B1 B2] and the
indefinite weight R_gamma = diag(-gamma^2 I, R). gamma is achievable by state feedback
when X >= 0 is stabilising and V = gamma^2 I - B1' X B1 > 0; then

    X~ = X + X B1 V^-1 B1' X,     K = (R + B2' X~ B2)^-1 B2' X~ A,     u = -K x

gives ||T_zw||_inf < gamma (discrete H-infinity state feedback, e.g. Green & Limebeer,
Linear Robust Control, ch. 11). As gamma -> infinity, X -> the LQR's Riccati solution and
K -> the discrete LQR gain (tested to 1e-9). python-control's ``hinfsyn`` (SLICOT) is not
used: it needs slycot, which switches python-control's own Riccati solvers and breaks the
frame DARE (docs/envelope.md); scipy's QZ-based DARE solver takes the indefinite weight.

:func:`design_hinf` scans rho (largest first) and, for each, gamma from 30 gamma_opt
down to 1.02 gamma_opt, and returns the first gain that meets the required margin at
every grid point. What it finds on the frame (docs/envelope.md): the fixed LQR fails off
the design point because its gain is too high there, so lowering gamma (more
attenuation, more gain) makes those points worse, and the design that meets the margin
is reached through rho, i.e. less state weight against the input weight.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from controllers.errors import DesignError
from controllers.linear_plant import LinearPlant
from controllers.lqr import StateFeedback, discretize
from controllers.robust import GridPlant, _scales, envelope_abscissa

__all__ = [
    "HinfSolution",
    "design_hinf",
    "hinf_gain",
    "hinf_norm",
    "optimal_gamma",
    "uncertainty_directions",
]


@dataclass(frozen=True)
class HinfSolution:
    """A feasible H-infinity state-feedback solution at one gamma.

    Attributes
    ----------
    gamma : float
        Attenuation level (the bound on ||T_zw||_inf).
    K : numpy.ndarray
        Gain (inputs x states), u = -K x.
    X : numpy.ndarray
        Stabilising solution of the gamma-DARE (>= 0).
    """

    gamma: float
    K: np.ndarray
    X: np.ndarray


def hinf_gain(A: np.ndarray, B1: np.ndarray, B2: np.ndarray, Q: np.ndarray,
              R: np.ndarray, gamma: float) -> HinfSolution | None:
    """State-feedback gain that achieves ||T_zw||_inf < ``gamma``, or None.

    Parameters
    ----------
    A, B1, B2 : array
        Discrete state update, disturbance and control input matrices.
    Q, R : array
        Weights: z = [Q^(1/2) x; R^(1/2) u] (Q >= 0, R > 0).
    gamma : float
        Attenuation level (> 0).

    Returns
    -------
    HinfSolution or None
        None when ``gamma`` is not achievable (no stabilising X >= 0 of the gamma-DARE,
        or gamma^2 I - B1' X B1 not positive definite).
    """
    p = B1.shape[1]
    B = np.hstack([B1, B2])
    Rg = sla.block_diag(-gamma ** 2 * np.eye(p), R)
    try:
        X = sla.solve_discrete_are(A, B, Q, Rg)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(X)):
        return None
    X = 0.5 * (X + X.T)
    scale = max(1.0, float(np.abs(X).max()))
    if np.linalg.eigvalsh(X).min() < -1e-9 * scale:
        return None
    V = gamma ** 2 * np.eye(p) - B1.T @ X @ B1
    V = 0.5 * (V + V.T)
    if np.linalg.eigvalsh(V).min() <= 1e-12 * gamma ** 2:
        return None
    Xt = X + X @ B1 @ np.linalg.solve(V, B1.T @ X)
    K = np.linalg.solve(R + B2.T @ Xt @ B2, B2.T @ Xt @ A)
    if np.abs(np.linalg.eigvals(A - B2 @ K)).max() >= 1.0:
        return None
    return HinfSolution(float(gamma), K, X)


def optimal_gamma(A: np.ndarray, B1: np.ndarray, B2: np.ndarray, Q: np.ndarray,
                  R: np.ndarray, rtol: float = 1e-4, gamma_max: float = 1e8
                  ) -> HinfSolution:
    """Smallest achievable gamma (bisection in log gamma, relative tolerance ``rtol``).

    Raises
    ------
    DesignError
        If even ``gamma_max`` is not achievable (the plant is not stabilisable through
        B2, or the weights are degenerate).
    """
    hi = hinf_gain(A, B1, B2, Q, R, gamma_max)
    if hi is None:
        raise DesignError(f"H-infinity state feedback: gamma = {gamma_max:g} is not "
                          "achievable (is the plant stabilisable by the chosen inputs?)")
    lo_g = 0.0
    # decade search downwards for an infeasible gamma, then bisection
    g = gamma_max
    while g > 1e-12:
        g /= 10.0
        s = hinf_gain(A, B1, B2, Q, R, g)
        if s is None:
            lo_g = g
            break
        hi = s
    if lo_g == 0.0:
        return hi
    while hi.gamma / lo_g - 1.0 > rtol:
        mid = math.sqrt(hi.gamma * lo_g)
        s = hinf_gain(A, B1, B2, Q, R, mid)
        if s is None:
            lo_g = mid
        else:
            hi = s
    return hi


def hinf_norm(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray | None = None,
              n_freq: int = 2000) -> float:
    """H-infinity norm of the stable discrete system (A, B, C, D) by a frequency sweep.

    Largest singular value over ``n_freq`` frequencies in [0, pi] (per sample), with a
    golden-section refinement around the three largest peaks (a 0.1 %-damped resonance
    comes out within 1e-6 relative, tested). Cost: ``n_freq`` complex solves of size n.
    """
    n = A.shape[0]
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else D
    eye = np.eye(n)

    def sigma(w: float) -> float:
        G = C @ np.linalg.solve(np.exp(1j * w) * eye - A, B) + D
        return float(np.linalg.svd(G, compute_uv=False)[0])

    # include the angles of the poles, where lightly damped peaks sit
    poles = np.abs(np.angle(np.linalg.eigvals(A)))
    grid = np.unique(np.concatenate([np.linspace(0.0, math.pi, n_freq), poles]))
    vals = np.array([sigma(w) for w in grid])
    best = float(vals.max())
    for k in np.argsort(vals)[-3:]:
        a, b = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        g = (math.sqrt(5.0) - 1.0) / 2.0
        c, d = b - g * (b - a), a + g * (b - a)
        fc, fd = sigma(c), sigma(d)
        for _ in range(60):
            if fc > fd:
                b, d, fd = d, c, fc
                c = b - g * (b - a)
                fc = sigma(c)
            else:
                a, c, fc = c, d, fd
                d = a + g * (b - a)
                fd = sigma(d)
        best = max(best, fc, fd)
    return best


def uncertainty_directions(grid: Sequence[GridPlant], nominal: int, x_scale: np.ndarray,
                           rank: int = 6) -> np.ndarray:
    """Disturbance matrix B1 (physical states x rank) from the envelope grid.

    The differences A_i - A_0 of the ZOH state matrices, in Bryson-scaled states
    (x = diag(x_scale) xs), are stacked side by side; their ``rank`` dominant left
    singular vectors, weighted by singular value / largest singular value, span the
    state-update directions that a change of operating point moves most.

    Parameters
    ----------
    grid : sequence of GridPlant
        Envelope grid plants (same model, same state order).
    nominal : int
        Index of the design point in ``grid``.
    x_scale : array
        Bryson state scales (physical units per scaled unit).
    rank : int
        Number of directions (>= 1; at most the rank of the stacked differences is used).
    """
    if not grid:
        raise DesignError("uncertainty_directions needs at least one grid point")
    n = grid[0].Ad.shape[0]
    if rank < 1:
        raise DesignError(f"rank = {rank} must be >= 1")
    S = np.asarray(x_scale, float)
    A0 = grid[nominal].Ad
    blocks = [(g.Ad - A0) * S[None, :] / S[:, None] for i, g in enumerate(grid)
              if i != nominal]
    if not blocks or max(float(np.abs(b).max()) for b in blocks) == 0.0:
        raise DesignError("the envelope grid does not change the plant: no uncertainty "
                          "directions (use more than one operating point)")
    U, s, _ = np.linalg.svd(np.hstack(blocks), full_matrices=False)
    r = min(rank, n, int(np.count_nonzero(s > 1e-12 * s[0])))
    return S[:, None] * (U[:, :r] * (s[:r] / s[0]))


def design_hinf(nominal: StateFeedback, design_plant: LinearPlant,
                grid: Sequence[GridPlant], *, margin: float = 0.3, rank: int = 6,
                rhos: Sequence[float] = (1.0, 0.7, 0.5, 0.35, 0.25, 0.18, 0.12, 0.08),
                n_gamma: int = 8, name: str | None = None,
                progress: Callable[[str], None] | None = None) -> StateFeedback:
    """H-infinity state feedback with the nominal LQR's weights, checked on the grid.

    Generalised plant at the design point (module docstring): disturbances at the
    controlled inputs (in the Bryson units of the inputs: robustness to input
    multiplicative uncertainty) and along the ``rank`` envelope uncertainty directions;
    outputs ``[rho Q^(1/2) x; R^(1/2) u]``. For each performance weight ``rho`` (largest
    first) and each gamma from 30 gamma_opt(rho) down to 1.02 gamma_opt(rho), the gain
    is checked on every grid point; the first that meets the margin is returned: the
    design with the most state performance, and within it the least aggressive gamma.
    If none meets it, the gain with the smallest grid max Re is returned with
    ``met = False``.

    Parameters
    ----------
    nominal : StateFeedback
        Discrete LQR (``design_lqr(..., sample_time=T)``): its Q, R, scales, operating
        point and inputs are used.
    design_plant : LinearPlant
        The plant the nominal was designed on (the H-infinity design point).
    grid : sequence of GridPlant
        Envelope grid (:func:`controllers.robust.envelope_plants`) with the nominal's
        sample time.
    margin : float
        Required margin (1/s): closed-loop max Re lambda <= -margin at every grid point.
    rank : int
        Number of envelope uncertainty directions (:func:`uncertainty_directions`;
        0 = input disturbances only).
    rhos : sequence of float
        Performance weights tried, in this order (each in (0, 1]).
    n_gamma : int
        Number of gamma values tried per weight.
    name : str, optional
        Controller name (default ``hinf-<inputs>``).
    progress : callable, optional
        Called with one line of text per checked design.

    Returns
    -------
    StateFeedback
        ``design_info`` holds ``type = "hinf"``, ``rho``, ``gamma``, ``gamma_opt``, the
        closed-loop max Re on the grid for this gain and for the nominal, ``met``, the
        number of designs checked and the gain change against the LQR in Bryson units.

    Raises
    ------
    DesignError
        If the nominal is continuous, lacks its weights, the grid is empty or a weight
        is outside (0, 1].
    """
    T = nominal.sample_time
    if T is None:
        raise DesignError("design_hinf needs a discrete nominal design (sample_time)")
    if not grid:
        raise DesignError("design_hinf needs at least one grid point")
    if not rhos or any(not (0.0 < float(r) <= 1.0) for r in rhos):
        raise DesignError(f"rhos = {list(rhos)!r}: every weight must be in (0, 1]")
    info = nominal.design_info
    if "Q" not in info or "R" not in info:
        raise DesignError("design_hinf needs the nominal LQR's weights (design_info Q, R)")
    Q = np.asarray(info["Q"], float)
    R = np.asarray(info["R"], float)
    ctl = list(nominal.controlled)
    A, Bd = discretize(np.asarray(design_plant.sys.A), np.asarray(design_plant.sys.B), T)
    B2 = Bd[:, ctl]
    g0 = GridPlant(float("nan"), "design", None, design_plant, A, Bd)
    x_scale = np.array([float(info.get("state_scale", {}).get(k, 1.0))
                        for k in nominal.measurements])
    x_scale = np.where(x_scale > 0, x_scale, 1.0)
    channels = [B2 @ np.linalg.inv(np.linalg.cholesky(R)).T]
    if rank > 0:
        channels.append(uncertainty_directions([g0, *grid], 0, x_scale, rank))
    B1 = np.hstack(channels)
    K0 = np.asarray(nominal.K, float)
    base = envelope_abscissa(K0, grid, ctl, T)
    chosen: tuple[float, HinfSolution, float, float] | None = None
    best: tuple[float, HinfSolution, float, float] | None = None
    checked = 0
    for rho in rhos:
        Qr = float(rho) ** 2 * Q
        opt = optimal_gamma(A, B1, B2, Qr, R)
        for gamma in np.geomspace(30.0 * opt.gamma, 1.02 * opt.gamma, n_gamma):
            s = hinf_gain(A, B1, B2, Qr, R, float(gamma))
            if s is None:
                continue
            worst = float(envelope_abscissa(s.K, grid, ctl, T).max())
            checked += 1
            if progress:
                progress(f"rho = {rho:g}, gamma = {gamma / opt.gamma:.3g} gamma_opt: "
                         f"max Re on the grid {worst:+.3f} 1/s")
            if best is None or worst < best[2]:
                best = (float(rho), s, worst, opt.gamma)
            if worst <= -margin:
                chosen = (float(rho), s, worst, opt.gamma)
                break
        if chosen is not None:
            break
    if best is None:
        raise DesignError("design_hinf: no weight gave a stabilising H-infinity gain")
    rho, sol, worst, gamma_opt = chosen if chosen is not None else best
    S = _scales(nominal, K0.shape[1], K0.shape[0])
    change = float(np.sqrt(np.mean(((sol.K - K0) / S) ** 2)))
    op = design_plant.operating_point_dict()
    out = dict(info)
    out.update({
        "type": "hinf", "nominal": nominal.name, "margin_required": margin,
        "rho": rho, "gamma": sol.gamma, "gamma_opt": gamma_opt,
        "uncertainty_rank": int(B1.shape[1] - len(ctl)),
        "design_point": {k: op[k] for k in ("v_kmh", "mu_level")},
        "max_re_grid": worst, "max_re_nominal_grid": float(base.max()),
        "grid": [g.label for g in grid], "designs_checked": checked,
        "gain_change_rms_bryson": change, "met": bool(worst <= -margin),
    })
    out.pop("result", None)
    label = nominal.name.split("-", 1)[-1] if "-" in nominal.name else nominal.name
    return StateFeedback(sol.K, nominal.x_op, nominal.u_op, ctl, nominal.measurements,
                         nominal.input_names, T, name or f"hinf-{label}", out)
