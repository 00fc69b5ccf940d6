"""Periodic orbits (limit cycles): detection, Newton shooting, Floquet multipliers.

A run from rest (or any start) is simulated until it settles; the period and a point
of the orbit are read from the upward crossings of the mean of ``omega``. The orbit is
then converged by single shooting on (x0, T): the casadi CVODES integrator of the
time-scaled DAE (:class:`plant.simulate.TimeScaledDae`) gives x(T; x0) and, by forward
sensitivities (AD through the integrator), the monodromy matrix dx(T)/dx0 and
dx(T)/dT = f(x(T)) exactly. Newton solves

    x(T; x0) - x0 = 0,    c^T (x0 - x_ref) = 0   (phase condition)

with the bordered Jacobian [[M - I, f(x(T))], [c^T, 0]]. The phase condition is the
Poincare section omega_1(0) = 0 (c = e_omega, x_ref = 0 there: on a periodic orbit the
mean of omega = d alpha/dt is exactly zero, so every orbit crosses it, and the point on
the section does not drift along the orbit during continuation); models without an
``omega`` state use the hyperplane through the guess normal to the flow,
c = f(x_guess). The Floquet
multipliers are the eigenvalues of the monodromy matrix M at the solution; one of them
is the trivial 1 (shift along the orbit); the orbit is stable if all others lie inside
the unit circle.

Reported per state and output (thesis 4.3.1, Figs. 4.5-4.7): amplitude = half
peak-to-peak, mean, and the phase of the first harmonic relative to ``alpha``
(positive = leads alpha).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from plant.errors import LimitCycleError, ModelError
from plant.params import BrakeParams
from plant.schedules import Schedule, step
from plant.simulate import SimResult, Simulator
from plant.symbolic import SymbolicModel

__all__ = [
    "LimitCycle",
    "LimitCycleError",
    "check_orbit",
    "converge_orbit",
    "equilibrium_text",
    "estimate_period",
    "find_limit_cycle",
    "orbit_from_guess",
]


@dataclass
class LimitCycle:
    """A converged periodic orbit.

    Attributes
    ----------
    model_name : str
        The model.
    x0 : numpy.ndarray
        A point of the orbit (SI units).
    period : float
        Period T (s).
    t : numpy.ndarray
        Times over one period (s), ``n + 1`` points from 0 to T.
    x, y : numpy.ndarray
        States and all outputs on ``t``.
    state_names, output_names : tuple of str
        Names.
    units : dict of str to str
        Units.
    floquet : numpy.ndarray
        Floquet multipliers (complex), sorted by modulus, descending.
    residual : float
        Scaled max-norm of x(T) - x0 at the solution.
    iterations : int
        Newton iterations.
    u : numpy.ndarray
        Constant inputs.
    p : numpy.ndarray
        Packed parameters.
    info : dict
        Tolerances and the start simulation's settings.
    """

    model_name: str
    x0: np.ndarray
    period: float
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]
    units: dict[str, str]
    floquet: np.ndarray
    residual: float
    iterations: int
    u: np.ndarray
    p: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def frequency(self) -> float:
        """Frequency 1/T (Hz)."""
        return 1.0 / self.period

    def __getitem__(self, name: str) -> np.ndarray:
        """History of a state or output over one period."""
        if name in self.state_names:
            return self.x[:, self.state_names.index(name)]
        if name in self.output_names:
            return self.y[:, self.output_names.index(name)]
        raise KeyError(f"{name!r} is not a state or output; available: "
                       f"{', '.join((*self.state_names, *self.output_names))}")

    @property
    def names(self) -> tuple[str, ...]:
        """States and outputs."""
        return (*self.state_names, *self.output_names)

    @property
    def amplitude(self) -> dict[str, float]:
        """Half peak-to-peak of every state and output (peaks refined by a parabola
        through the three samples around each extremum of the periodic samples)."""
        return {n: 0.5 * (_extremum(self[n][:-1], 1) - _extremum(self[n][:-1], -1))
                for n in self.names}

    @property
    def mean(self) -> dict[str, float]:
        """Mean over one period of every state and output (trapezoidal)."""
        return {n: float(np.trapezoid(self[n], self.t) / self.period) for n in self.names}

    def harmonic(self, name: str) -> complex:
        """Complex first-harmonic coefficient of ``name`` (exp(i w t) convention)."""
        v = self[name][:-1]
        k = np.arange(v.size)
        return complex(2.0 / v.size * np.sum(v * np.exp(-2j * np.pi * k / v.size)))

    def phase_deg(self, reference: str | None = None) -> dict[str, float]:
        """Phase of the first harmonic relative to ``reference`` (default the first
        magnet's alpha) in degrees, wrapped to (-180, 180]; positive = leads."""
        ref = reference or self.state_names[0]
        c_ref = self.harmonic(ref)
        out = {}
        for n in self.names:
            c = self.harmonic(n)
            if abs(c) < 1e-14 * (1.0 + abs(self.mean[n])):
                continue
            d = np.degrees(np.angle(c / c_ref))
            out[n] = float(d if d > -180.0 else d + 360.0)
        return out

    @property
    def nontrivial_multipliers(self) -> np.ndarray:
        """Floquet multipliers without the trivial one (closest to 1)."""
        k = int(np.argmin(np.abs(self.floquet - 1.0)))
        return np.delete(self.floquet, k)

    @property
    def stable(self) -> bool:
        """All non-trivial Floquet multipliers inside the unit circle (asymptotic
        orbital stability)."""
        return bool(np.all(np.abs(self.nontrivial_multipliers) < 1.0))

    @property
    def neutral_multipliers(self) -> int:
        """Number of non-trivial multipliers on the unit circle (| |mu| - 1 | < 1e-6).

        Non-zero e.g. for the parallel double model with the default coupling, which is
        two uncoupled copies of the single model: the relative phase of the two cycles
        is neutral, so the orbit is stable but not asymptotically stable.
        """
        return int(np.sum(np.abs(np.abs(self.nontrivial_multipliers) - 1.0) < 1e-6))

    def summary(self) -> dict:
        """The stable JSON of ``mtbctl limitcycle`` (docs/timedomain.md)."""
        return {
            "model": self.model_name,
            "frequency_hz": self.frequency,
            "period_s": self.period,
            "amplitude": self.amplitude,
            "mean": self.mean,
            "phase_deg": self.phase_deg(),
            "floquet_multipliers": [{"re": float(m.real), "im": float(m.imag),
                                     "abs": float(abs(m))} for m in self.floquet],
            "stable": self.stable,
            "neutral_multipliers": self.neutral_multipliers,
            "residual": self.residual,
            "iterations": self.iterations,
        }


def _extremum(v: np.ndarray, sign: int) -> float:
    """Maximum (sign 1) or minimum (-1) of periodic samples, parabola-refined."""
    w = sign * v
    k = int(np.argmax(w))
    a, b, c = w[k - 1], w[k], w[(k + 1) % w.size]
    den = a - 2 * b + c
    peak = b - 0.125 * (c - a) ** 2 / den if den < 0 else b
    return float(sign * peak)


def estimate_period(res: SimResult, signal: str | None = None, n_periods: int = 6
                    ) -> tuple[float, float, np.ndarray]:
    """Period, time and state of the last upward mean crossing of ``signal``.

    Parameters
    ----------
    res : SimResult
        A simulation that has (nearly) settled on an orbit.
    signal : str, optional
        State used for the crossings (default: the second state, ``omega``).
    n_periods : int
        Number of last periods averaged.

    Returns
    -------
    period, t_cross, x_cross
    """
    name = signal or res.state_names[1]
    v = res[name]
    tail = res.t >= res.t[-1] - 0.5 * (res.t[-1] - res.t[0])
    v0 = v - np.mean(v[tail])
    k = np.nonzero((v0[:-1] < 0) & (v0[1:] >= 0))[0]
    if k.size < 3:
        raise LimitCycleError(
            f"the simulation shows fewer than 3 oscillations of {name!r}; it does not "
            "settle on a periodic orbit (stable steady state?)"
        )
    frac = -v0[k] / (v0[k + 1] - v0[k])
    tc = res.t[k] + frac * (res.t[k + 1] - res.t[k])
    periods = np.diff(tc)[-n_periods:]
    j = k[-1]
    return float(np.mean(periods)), float(res.t[j]), res.x[j].copy()


class _Shooter:
    """Compiled shooting map (x0, T) -> (x(T), dx(T)/d(x0, T)) for constant inputs."""

    def __init__(self, model: SymbolicModel, params: BrakeParams, rtol: float, atol: float,
                 u: np.ndarray | None = None) -> None:
        sim = Simulator(model, params, rtol=rtol, atol=atol)
        if u is not None:
            sim.u_hold = np.atleast_1d(np.asarray(u, dtype=float))
        self.sim = sim
        F = sim.integrator()
        x0 = ca.MX.sym("x0", model.n_states)
        T = ca.MX.sym("T")
        q = ca.vertcat(0.0, T, ca.DM(sim.u_hold), ca.DM(sim.p))
        xf = F(x0=x0, p=q)["xf"]
        z = ca.vertcat(x0, T)
        self.fn = ca.Function("shoot", [x0, T], [xf, ca.jacobian(xf, z)])

    def __call__(self, x0: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
        if not (np.all(np.isfinite(x0)) and np.isfinite(T) and T > 0):
            raise LimitCycleError(f"shooting left the valid range (T = {T:.3g} s)")
        try:
            xf, J = self.fn(x0, T)
        except RuntimeError as exc:  # CVODES failure (too much work, step size ...)
            raise LimitCycleError(f"integration over one period failed: {exc}") from None
        return xf.full().ravel(), J.full()


def converge_orbit(model: SymbolicModel, params: BrakeParams, x_guess: np.ndarray,
                   T_guess: float, *, rtol: float = 1e-10, atol: float = 1e-12,
                   tol: float = 1e-9, max_iter: int = 30, n_points: int = 2000,
                   u: np.ndarray | None = None, shooter: _Shooter | None = None,
                   verbose: bool = False) -> LimitCycle:
    """Newton shooting on (x0, T) from a guess; see the module docstring.

    Parameters
    ----------
    model, params : SymbolicModel, BrakeParams
        The autonomous system (constant inputs ``u`` or ``params.u_src``).
    x_guess, T_guess : array, float
        Start point on (or near) the orbit and period (s).
    rtol, atol : float
        Integrator tolerances.
    tol : float
        Convergence: |x(T) - x0| below ``tol`` times each state's peak-to-peak on the
        orbit, or below the integrator's noise floor 100 (rtol |x| + atol) (small
        orbits near a Hopf point, where a Floquet multiplier approaches 1 and the
        Newton step is ill-conditioned), or a Newton step below ``tol``.
    max_iter : int
        Newton iterations.
    n_points : int
        Samples over the period for amplitudes, means and phases.
    u : array, optional
        Constant inputs (default ``params.u_src``).
    verbose : bool
        Print the Newton history.

    Raises
    ------
    LimitCycleError
        If Newton does not converge or the orbit collapses onto the steady state.
    """
    sh = shooter or _Shooter(model, params, rtol, atol, u)
    sim = sh.sim
    n = model.n_states
    x = np.asarray(x_guess, dtype=float).copy()
    T = float(T_guess)
    x_ref = x.copy()
    omegas = [i for i, nm in enumerate(model.state_names) if nm.startswith("omega")]
    if omegas:
        f_ref = np.zeros(n)
        f_ref[omegas[0]] = 1.0
        x_ref[omegas[0]] = 0.0
    else:
        f_ref = sim.model.rhs(x_ref, sim.u_hold, sim.p)
    scale = None
    res_norm = np.inf
    for it in range(1, max_iter + 1):
        xf, J = sh(x, T)
        if scale is None:
            # Scale of each state: its excursion along a first pass over the guess.
            X = _orbit_samples(sim, x, T, 200)
            scale = np.maximum(np.ptp(X, axis=0), 1e-9 * (np.abs(X).max(axis=0) + 1e-12))
        Mmat = J[:, :n]
        fT = J[:, n]
        r = np.r_[xf - x, f_ref @ (x - x_ref)]
        res_norm = float(np.max(np.abs(r[:n]) / scale))
        # Integrator noise floor of x(T) per state: ~ 100 (rtol |x| + atol).
        noise = 100.0 * (sim.rtol * np.abs(xf) + sim.atol)
        if it > 1 and np.all(np.abs(r[:n]) <= np.maximum(tol * scale, noise)):
            break  # x(T) = x0 to tol of the amplitude, or to the integrator's accuracy
        Jb = np.zeros((n + 1, n + 1))
        Jb[:n, :n] = Mmat - np.eye(n)
        Jb[:n, n] = fT
        Jb[n, :n] = f_ref
        S = np.r_[scale, T]  # column scaling for conditioning
        try:
            dz = -S * np.linalg.solve(Jb * S[None, :], r)
        except np.linalg.LinAlgError as exc:
            raise LimitCycleError(f"singular shooting Jacobian at iteration {it}") from exc
        lam = 1.0
        if abs(dz[n]) > 0.2 * T:  # keep the period positive and the step local
            lam = 0.2 * T / abs(dz[n])
        x = x + lam * dz[:n]
        T = T + lam * dz[n]
        step_norm = float(np.max(np.abs(dz[:n]) / scale))
        if verbose:
            print(f"shooting it {it}: residual {res_norm:.3e} step {step_norm:.3e} T {T:.6g}")
        if step_norm < tol:
            break
    else:
        raise LimitCycleError(f"Newton shooting did not converge in {max_iter} iterations "
                              f"(scaled residual {res_norm:.3g})")
    xf, J = sh(x, T)
    res_norm = float(np.max(np.abs(xf - x) / scale))
    t = np.linspace(0.0, T, n_points + 1)
    X = _orbit_samples(sim, x, T, n_points)
    if np.max(np.ptp(X, axis=0) / np.maximum(scale, 1e-300)) < 1e-3:
        raise LimitCycleError("the orbit collapsed onto the steady state (zero amplitude)")
    floq = np.linalg.eigvals(J[:, :n])
    floq = floq[np.argsort(-np.abs(floq))]
    check_orbit(X, floq, sim.rtol, sim.atol)
    U = np.tile(sim.u_hold, (t.size, 1))
    Y = sim.outputs(t, X, U)
    return LimitCycle(
        model_name=model.name, x0=x, period=T, t=t, x=X, y=Y,
        state_names=model.state_names, output_names=model.output_names,
        units=dict(model.units), floquet=floq, residual=res_norm, iterations=it,
        u=sim.u_hold.copy(), p=sim.p.copy(), info={"rtol": sim.rtol, "atol": sim.atol},
    )


TRIVIAL_MULTIPLIER_TOL = 1e-3
"""Largest distance |mu - 1| of the trivial Floquet multiplier of an accepted orbit."""

AMPLITUDE_NOISE_FACTOR = 1e3
"""An accepted orbit's peak-to-peak excursion must exceed this many times the integrator's
error level rtol |x| + atol in at least one state."""


def check_orbit(X: np.ndarray, floquet: np.ndarray, rtol: float, atol: float) -> None:
    """Refuse a converged "orbit" that is not a periodic orbit of the flow.

    A true periodic orbit has the trivial Floquet multiplier 1 (a shift along the orbit
    maps it onto itself) and an excursion well above the integrator's error. Shooting
    from a run that decays onto a stable focus can meet its residual test on an orbit
    of round-off size whose monodromy matrix is exp(A T): every multiplier is then
    inside the unit circle and none is 1. Both conditions are checked here.

    Raises
    ------
    LimitCycleError
        Naming the violated condition.
    """
    gap = float(np.min(np.abs(np.asarray(floquet) - 1.0)))
    if not gap <= TRIVIAL_MULTIPLIER_TOL:
        raise LimitCycleError(f"no limit cycle: the converged orbit has no trivial Floquet "
                              f"multiplier (closest to 1 at distance {gap:.3g}, "
                              f"tolerance {TRIVIAL_MULTIPLIER_TOL:g})")
    X = np.asarray(X)
    noise = rtol * np.abs(X).max(axis=0) + atol
    ratio = float(np.max(np.ptp(X, axis=0) / noise))
    if not ratio >= AMPLITUDE_NOISE_FACTOR:
        raise LimitCycleError(f"no limit cycle: the orbit's amplitude is at the integrator's "
                              f"error level ({ratio:.3g} x rtol |x| + atol)")


def equilibrium_text(model: SymbolicModel, params: BrakeParams) -> str:
    """``the equilibrium is stable (max Re λ = -3.1 1/s)`` for error messages."""
    from plant.errors import SteadyStateError
    from plant.linearize import linearize_at

    try:
        _, ss = linearize_at(model, params)
    except (SteadyStateError, ModelError) as exc:
        return f"no steady state either ({exc})"
    re = float(np.max(np.linalg.eigvals(np.asarray(ss.A)).real))
    kind = "stable" if re < 0 else "unstable"
    return f"the equilibrium is {kind} (max Re λ = {re:.4g} 1/s)"


def _orbit_samples(sim: Simulator, x0: np.ndarray, T: float, n: int) -> np.ndarray:
    F = sim.integrator(np.linspace(0.0, 1.0, n + 1)[1:])
    try:
        r = F(x0=x0, p=sim.dae.pack_q(0.0, T, sim.u_hold, sim.p))
    except RuntimeError as exc:
        raise LimitCycleError(f"integration over one period failed: {exc}") from None
    return np.vstack([x0[None, :], r["xf"].full().T])


def orbit_from_guess(model: SymbolicModel, params: BrakeParams, x_guess: np.ndarray,
                     T_guess: float, **kwargs) -> LimitCycle:
    """Alias of :func:`converge_orbit` for continuation code."""
    return converge_orbit(model, params, x_guess, T_guess, **kwargs)


def find_limit_cycle(model: SymbolicModel, params: BrakeParams, *, t_end: float = 10.0,
                     u_step: Schedule | None = None, x0=None, rtol: float = 1e-10,
                     atol: float = 1e-12, sim_rtol: float = 1e-8, n_points: int = 2000,
                     ) -> tuple[LimitCycle, SimResult]:
    """Simulate from rest (voltage step at 0.3 s as in Fig. 4.5), then converge the orbit.

    Parameters
    ----------
    model, params : SymbolicModel, BrakeParams
        System; the orbit is converged at the constant input ``params.u_src``.
    t_end : float
        Length of the start simulation (s); docs/model_notes.md: >= 8 s for Table 4.1.
    u_step : Schedule, optional
        Input schedule of the start run (default: 0 -> u_src at 0.3 s).
    x0 : array, optional
        Start state (default rest; double models get a 1e-4 rad asymmetric nudge so
        that the asymmetric mode is excited).
    rtol, atol : float
        Shooting integrator tolerances.
    sim_rtol : float
        Start simulation relative tolerance.
    n_points : int
        Samples over the period.

    Returns
    -------
    (LimitCycle, SimResult)
    """
    if model.n_inputs != 1:
        raise ModelError("find_limit_cycle expects a model with one input (u_src)")
    if model.info.steady_state is not None:
        # 88 stiff states (contact modes ~7e4 1/s): a 10 s CVODES start run plus shooting
        # with full sensitivities at rtol 1e-10 takes many minutes without converging
        raise ModelError(
            f"the limit cycle (and its energy balance) is converged by shooting from a run "
            f"from rest, which serves the lever models (single, double, four-magnet-lever); "
            f"the multi-contact model {model.name!r} is analysed by its modes over speed "
            "('mtbctl modes --sweep', 'mtbctl designs') and its braking run "
            "('mtbctl designs --braking', thesis 5.3)")
    sched = u_step or step(0.3, 0.0, params.u_src)
    if x0 is None:
        x0 = np.zeros(model.n_states)
        if len(model.magnet_states) > 1:
            x0[model.magnet_states[0][0]] = 1e-4
            x0[model.magnet_states[1][0]] = -1e-4
    sim = Simulator(model, params, inputs={model.input_names[0]: sched}, rtol=sim_rtol,
                    atol=sim_rtol * 1e-2)
    res = sim.run(t_end, x0, dt_out=2.5e-4)
    if not np.all(np.isfinite(res.x)):
        raise LimitCycleError("the start simulation diverged")
    try:
        T, _, x_c = estimate_period(res)
        lc = converge_orbit(model, params, x_c, T, rtol=rtol, atol=atol, n_points=n_points)
    except LimitCycleError as exc:
        text = str(exc)
        if not text.startswith("no limit cycle"):
            text = f"no limit cycle: {text}"
        raise LimitCycleError(f"{text}; {equilibrium_text(model, params)}") from None
    lc.info.update(start_t_end=t_end)
    return lc, res
