"""Hopf bifurcations along a parameter and continuation of the periodic branch.

Beyond the thesis (it lists the nonlinear analysis as future work, 7.2):

- **Hopf points**: along any numeric parameter (``C_rot``, ``u_src``, ``mu_G``,
  ``k_mu``, ``v`` ...) the steady state is followed (warm-started Newton) and the
  eigenvalues of its exact AD Jacobian are computed with numpy; a Hopf point is where
  the real part of a complex pair changes sign. It is refined by Brent's method to
  ~1e-12 in the parameter.
- **First Lyapunov coefficient** l1 (Kuznetsov, Elements of Applied Bifurcation Theory,
  3rd ed., eq. (3.20))::

      l1 = 1/(2 w) Re[ <p, C(q,q,qb)> - 2 <p, B(q, A^-1 B(q,qb))>
                       + <p, B(qb, (2iw I - A)^-1 B(q,q))> ]

  with A q = i w q, A^T p = -i w p, <q,q> = <p,q> = 1, <u,v> = conj(u)^T v and the
  multilinear forms B, C of f at the steady state by AD (nested ``jtimes``, exact).
  l1 < 0: supercritical (a small stable limit cycle is born on the unstable side);
  l1 > 0: subcritical (an unstable cycle exists on the stable side).
- **Branch**: starting on the normal-form prediction x = x_eq + 2 r Re(q e^{iwt}),
  r = sqrt(-beta / (w l1)) near the Hopf point (Kuznetsov's l1 = Re c1 / w), the
  periodic orbit is converged by Newton shooting
  (:func:`plant.limit_cycle.converge_orbit`) and continued in the parameter with a
  secant predictor; the parameter steps are quadratic in the distance from the
  Hopf point so the amplitude steps are about even. Stability from the Floquet
  multipliers.

Library evaluation: of the continuation packages on PyPI, ``pycobi`` and
``bifpy`` wrap the Fortran Auto-07p (a toolchain build outside PyPI), ``pydstool``
(PyCont) was last released in 2020, ``pacopy`` continues steady states only,
``bice`` is PDE-oriented with finite-difference Jacobians (findiff/numdifftools), and
``pycont-lite`` (0.x) is matrix-free with its own time stepping. None would use the
exact AD Jacobians and CVODES sensitivities the casadi model already has, which make
the monodromy matrix exact; for a 3-6 state system a direct shooting continuation is
a few hundred lines. We therefore write it on casadi.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np
from scipy.optimize import brentq

from plant.errors import ModelError, ParameterError, SteadyStateError
from plant.limit_cycle import LimitCycle, LimitCycleError, converge_orbit
from plant.linearize import linear_matrices
from plant.operating_point import OperatingPoint, find_steady_state
from plant.params import BrakeParams
from plant.progress import ProgressFn, report
from plant.symbolic import SymbolicModel

__all__ = [
    "BranchPoint",
    "HopfPoint",
    "HopfResult",
    "continue_branch",
    "critical_real_part",
    "find_hopf_points",
    "hopf_analysis",
    "lyapunov_coefficient",
    "with_param",
]


def with_param(params: BrakeParams, name: str, value: float) -> BrakeParams:
    """``params`` with the numeric field ``name`` set to ``value`` (validated)."""
    if name not in params.to_dict() or isinstance(getattr(params, name, None), str):
        raise ParameterError(f"{name!r} is not a numeric parameter that can be varied")
    return params.replace(**{name: float(value)})


@dataclass(frozen=True)
class HopfPoint:
    """A Hopf bifurcation of the steady state.

    Attributes
    ----------
    param : str
        Parameter varied.
    value : float
        Its value at the Hopf point (SI units).
    frequency_hz : float
        Frequency of the critical pair (Hz).
    lyapunov_coefficient : float
        First Lyapunov coefficient l1 (normalisation <q,q> = 1, SI state units).
    type : str
        ``supercritical`` (l1 < 0) or ``subcritical`` (l1 > 0).
    crossing_speed : float
        d Re(lambda)/d param at the point (1/s per parameter unit).
    x_eq : numpy.ndarray
        Steady state at the Hopf point.
    q : numpy.ndarray
        Critical right eigenvector (complex).
    """

    param: str
    value: float
    frequency_hz: float
    lyapunov_coefficient: float
    type: str
    crossing_speed: float
    x_eq: np.ndarray
    q: np.ndarray

    def summary(self) -> dict:
        """JSON entry of ``mtbctl hopf`` ``points``."""
        return {"value": self.value, "frequency_hz": self.frequency_hz,
                "lyapunov_coefficient": self.lyapunov_coefficient, "type": self.type,
                "crossing_speed": self.crossing_speed}


@dataclass(frozen=True)
class BranchPoint:
    """One converged periodic orbit of the branch."""

    parameter: float
    amplitude: float
    period: float
    stable: bool
    max_multiplier: float

    def summary(self) -> dict:
        """JSON entry of ``mtbctl hopf`` ``branch``."""
        return {"parameter": self.parameter, "amplitude": self.amplitude,
                "period": self.period, "stable": self.stable,
                "max_nontrivial_multiplier": self.max_multiplier}


@dataclass
class HopfResult:
    """Hopf points along a parameter range and the branch from the first one."""

    param: str
    values: np.ndarray
    real_parts: np.ndarray
    points: list[HopfPoint]
    branch: list[BranchPoint]
    amplitude_of: str
    model_name: str
    orbits: list[LimitCycle] = field(default_factory=list, repr=False)
    branch_end: str = ""

    @property
    def unresolved(self) -> list[float]:
        """Scan values without a steady state (the scan cannot see a Hopf point there)."""
        return [float(v) for v, r in zip(self.values, self.real_parts) if not np.isfinite(r)]

    @property
    def resolution_note(self) -> str:
        """What the scan could not resolve ("" if every scan point has a steady state)."""
        bad = self.unresolved
        if not bad:
            return ""
        return (f"no steady state at {len(bad)} of {len(self.values)} scan values of "
                f"{self.param} (first {bad[0]:.6g}); Hopf points between them and their "
                "neighbours cannot be detected: narrow --range or raise --n-scan")

    def summary(self) -> dict:
        """The stable JSON of ``mtbctl hopf`` (non-finite scan values are null)."""
        return {"model": self.model_name, "param": self.param,
                "amplitude_of": self.amplitude_of,
                "points": [p.summary() for p in self.points],
                "branch": [b.summary() for b in self.branch],
                "branch_end": self.branch_end,
                "scan": {"values": self.values.tolist(),
                         "max_real_part": self.real_parts.tolist()},
                "unresolved_values": self.unresolved,
                "resolved": not self.unresolved,
                "note": self.resolution_note}


def _steady(model, params, x0=None) -> OperatingPoint:
    return find_steady_state(model, params, x0=x0)


def _pair_real(A: np.ndarray, im_min: float = 1e-6) -> tuple[float, complex]:
    ev = np.linalg.eigvals(A)
    cplx = ev[ev.imag > im_min]
    if cplx.size == 0:
        return -np.inf, 0j
    k = int(np.argmax(cplx.real))
    return float(cplx[k].real), complex(cplx[k])


def critical_real_part(model: SymbolicModel, params: BrakeParams, name: str, value: float,
                       x0=None) -> tuple[float, complex, OperatingPoint]:
    """Largest real part of a complex eigenvalue pair at ``name = value``."""
    op = _steady(model, with_param(params, name, value), x0)
    re, lam = _pair_real(linear_matrices(model, op).A)
    return re, lam, op


def find_hopf_points(model: SymbolicModel, params: BrakeParams, name: str, lo: float,
                     hi: float, n_scan: int = 41, xtol: float = 1e-13
                     ) -> tuple[np.ndarray, np.ndarray, list[tuple[float, OperatingPoint]]]:
    """Scan ``name`` over [lo, hi] and refine the sign changes of the critical real part.

    Returns
    -------
    values, real_parts : numpy.ndarray
        The scan.
    roots : list of (value, OperatingPoint)
        Hopf parameter values with their steady states.
    """
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise ParameterError(f"--range needs LO < HI (got {lo}, {hi})")
    values = np.linspace(lo, hi, n_scan)
    re = np.full(n_scan, np.nan)
    ops: list[OperatingPoint | None] = [None] * n_scan
    x_prev = None
    for k, v in enumerate(values):
        try:
            re[k], _, op_k = critical_real_part(model, params, name, v, x_prev)
            ops[k], x_prev = op_k, op_k.x
        except SteadyStateError:
            x_prev = None
    roots = []
    for k in range(n_scan - 1):
        op_warm = ops[k]
        if op_warm is None or not np.isfinite(re[k + 1]) or re[k] * re[k + 1] > 0:
            continue
        x_warm = op_warm.x

        def g(v, x_warm=x_warm):
            return critical_real_part(model, params, name, v, x_warm)[0]

        v_h = brentq(g, values[k], values[k + 1], xtol=xtol * max(1.0, abs(values[k])),
                     rtol=4 * np.finfo(float).eps)
        roots.append((float(v_h), _steady(model, with_param(params, name, v_h), x_warm)))
    return values, re, roots


@lru_cache(maxsize=16)
def _forms(model: SymbolicModel) -> tuple[ca.Function, ca.Function]:
    x, u, p = model.x, model.u, model.p
    a = ca.SX.sym("a", model.n_states)
    b = ca.SX.sym("b", model.n_states)
    c = ca.SX.sym("c", model.n_states)
    Ba = ca.jtimes(ca.jtimes(model.xdot, x, a), x, b)
    Cabc = ca.jtimes(Ba, x, c)
    return (ca.Function("B", [x, u, p, a, b], [Ba]),
            ca.Function("C", [x, u, p, a, b, c], [Cabc]))


def lyapunov_coefficient(model: SymbolicModel, op: OperatingPoint
                         ) -> tuple[float, float, np.ndarray]:
    """First Lyapunov coefficient at a Hopf point (Kuznetsov (3.20)).

    Returns
    -------
    l1 : float
        First Lyapunov coefficient (< 0 supercritical).
    omega : float
        Critical angular frequency (rad/s).
    q : numpy.ndarray
        Critical eigenvector with <q,q> = 1.
    """
    A = linear_matrices(model, op).A
    ev, V = np.linalg.eig(A)
    cand = np.nonzero(ev.imag > 1e-6)[0]
    if cand.size == 0:
        raise ModelError("no complex eigenvalue pair at this steady state (not a Hopf point)")
    k = cand[np.argmin(np.abs(ev[cand].real))]
    w = float(ev[k].imag)
    q = V[:, k] / np.linalg.norm(V[:, k])
    evT, W = np.linalg.eig(A.T)
    j = int(np.argmin(np.abs(evT - (-1j * w))))
    pv = W[:, j]
    pv = pv / np.conj(np.vdot(pv, q))  # <p, q> = conj(p)^T q = 1
    Bf, Cf = _forms(model)
    x, u, pp = op.x, op.u, op.p

    def B(v1, v2):
        def r(a, b):
            return np.asarray(Bf(x, u, pp, a, b)).ravel()
        return (r(v1.real, v2.real) - r(v1.imag, v2.imag)
                + 1j * (r(v1.real, v2.imag) + r(v1.imag, v2.real)))

    def C(v1, v2, v3):
        out = np.zeros(model.n_states, dtype=complex)
        for s1, a in ((1, v1.real), (1j, v1.imag)):
            for s2, b in ((1, v2.real), (1j, v2.imag)):
                for s3, c in ((1, v3.real), (1j, v3.imag)):
                    out += s1 * s2 * s3 * np.asarray(Cf(x, u, pp, a, b, c)).ravel()
        return out

    qb = np.conj(q)
    n = model.n_states
    term = (np.vdot(pv, C(q, q, qb))
            - 2 * np.vdot(pv, B(q, np.linalg.solve(A, B(q, qb))))
            + np.vdot(pv, B(qb, np.linalg.solve(2j * w * np.eye(n) - A, B(q, q)))))
    return float(np.real(term) / (2 * w)), w, q


def continue_branch(model: SymbolicModel, params: BrakeParams, hopf: HopfPoint, end: float,
                    n_points: int = 12, amplitude_of: str | None = None,
                    rtol: float = 1e-10, atol: float = 1e-12, first: float = 1e-3,
                    progress: ProgressFn | None = None
                    ) -> tuple[list[BranchPoint], list[LimitCycle], str]:
    """Continue the periodic orbit born at ``hopf`` towards the parameter value ``end``.

    Parameters
    ----------
    model, params : SymbolicModel, BrakeParams
        System.
    hopf : HopfPoint
        Start.
    end : float
        Last parameter value (on the side where the cycle exists).
    n_points : int
        Number of orbits; parameter steps grow quadratically from the Hopf point.
    amplitude_of : str, optional
        State or output whose half peak-to-peak is the amplitude (default first state).
    first : float
        Distance of the first orbit from the Hopf point, as a fraction of ``end - value``.
    progress : ProgressFn, optional
        ``progress(done, total, label)`` in orbits after each target orbit
        (:mod:`plant.progress`).

    Returns
    -------
    branch, orbits, end_reason
        Converged branch points, their orbits and why the continuation ended.
    """
    name = amplitude_of or model.state_names[0]
    d_total = end - hopf.value
    s = np.sqrt(first) + (1 - np.sqrt(first)) * np.linspace(0.0, 1.0, n_points)
    values = hopf.value + d_total * s**2
    branch: list[BranchPoint] = []
    orbits: list[LimitCycle] = []
    guesses: list[tuple[float, np.ndarray, float]] = []
    targets = [float(v) for v in values]
    n_done, n_fail = 0, 0
    end_reason = "reached the end of the range"
    while targets:
        val = targets[0]
        pk = with_param(params, hopf.param, val)
        op = _steady(model, pk, hopf.x_eq)
        # Predictor in s = sqrt(|param - hopf|), in which the branch is ~linear near the
        # Hopf point; deviations from the steady state at each parameter value.
        s_new = np.sqrt(abs(val - hopf.value))
        if len(guesses) >= 2:
            (s1, d1, T1), (s2, d2, T2) = guesses[-2], guesses[-1]
            th = (s_new - s2) / (s2 - s1)
            xg, Tg = op.x + d2 + th * (d2 - d1), T2 + th * (T2 - T1)
        elif len(guesses) == 1:
            s1, d1, T1 = guesses[-1]
            xg, Tg = op.x + d1 * s_new / s1, T1
        else:
            l1 = hopf.lyapunov_coefficient
            beta = hopf.crossing_speed * (val - hopf.value)
            w = 2 * np.pi * hopf.frequency_hz
            r = np.sqrt(max(-beta / (w * l1), 0.0)) if l1 != 0 else 0.0
            if r == 0.0:
                raise LimitCycleError(
                    f"no cycle predicted at {hopf.param} = {val:g} on this side of the "
                    f"{hopf.type} Hopf point (beta = {beta:.3g}, l1 = {l1:.3g})")
            q = hopf.q
            omegas = [i for i, nm in enumerate(model.state_names) if nm.startswith("omega")]
            if omegas and abs(q[omegas[0]]) > 0:  # start on the section omega = 0
                q = q * 1j * np.conj(q[omegas[0]]) / abs(q[omegas[0]])
            xg = op.x + 2 * r * np.real(q)
            Tg = 1.0 / hopf.frequency_hz
        try:
            lc = converge_orbit(model, pk, xg, Tg, rtol=rtol, atol=atol, n_points=600)
        except LimitCycleError as exc:
            n_fail += 1
            v_last = hopf.value + np.sign(val - hopf.value) * (
                guesses[-1][0] ** 2 if guesses else 0.0)
            if not guesses or n_fail > 6 or abs(val - v_last) < 1e-4 * abs(d_total):
                # fold, grazing (e.g. the sliding speed reaching zero) or end of the
                # branch: report what was converged and why it stopped
                last = str(exc).strip().splitlines()[-1] if str(exc).strip() else "failed"
                end_reason = (f"stopped at {hopf.param} = {val:.6g} (last converged "
                              f"{v_last:.6g}): {last[-160:]}")
                break
            targets.insert(0, 0.5 * (v_last + val))  # halve the step
            continue
        n_fail = 0
        targets.pop(0)
        orbits.append(lc)
        guesses.append((s_new, lc.x0 - op.x, lc.period))
        mult = float(np.max(np.abs(lc.nontrivial_multipliers)))
        branch.append(BranchPoint(float(val), lc.amplitude[name], lc.period, lc.stable, mult))
        if val in values:
            n_done += 1
            report(progress, n_done, n_points, f"{hopf.param} = {val:.4g}")
    return branch, orbits, end_reason


def hopf_analysis(model: SymbolicModel, params: BrakeParams, name: str, lo: float,
                  hi: float, *, n_scan: int = 41, n_branch: int = 12,
                  amplitude_of: str | None = None, branch_to: float | None = None,
                  progress: ProgressFn | None = None) -> HopfResult:
    """Hopf points of ``name`` in [lo, hi] and the periodic branch of the first one.

    The branch is continued from the first Hopf point to ``branch_to`` (default: the end
    of the range on the side where the cycle exists: the unstable side for a
    supercritical point, the stable side for a subcritical one).
    """
    values, re, roots = find_hopf_points(model, params, name, lo, hi, n_scan)
    if not np.isfinite(re).any():
        raise SteadyStateError(f"no steady state at any of the {n_scan} scan values of "
                               f"{name} in [{lo:g}, {hi:g}]; the Hopf scan cannot resolve "
                               "this range")
    points = []
    for v_h, op in roots:
        l1, w, q = lyapunov_coefficient(model, op)
        dv = 1e-6 * max(1.0, abs(v_h))
        r_p = critical_real_part(model, params, name, v_h + dv, op.x)[0]
        r_m = critical_real_part(model, params, name, v_h - dv, op.x)[0]
        slope = (r_p - r_m) / (2 * dv)
        points.append(HopfPoint(name, v_h, w / (2 * np.pi), l1,
                                "supercritical" if l1 < 0 else "subcritical", slope, op.x, q))
    branch: list[BranchPoint] = []
    orbits: list[LimitCycle] = []
    end_reason = "no branch computed"
    if points and n_branch > 0:
        h = points[0]
        if branch_to is None:
            # Cycle exists where beta / l1 < 0.
            side = -np.sign(h.lyapunov_coefficient) * np.sign(h.crossing_speed)
            branch_to = hi if side > 0 else lo
        branch, orbits, end_reason = continue_branch(model, params, h, branch_to, n_branch,
                                                     amplitude_of, progress=progress)
    return HopfResult(name, values, re, points, branch,
                      amplitude_of or model.state_names[0], model.name, orbits,
                      branch_end=end_reason)
