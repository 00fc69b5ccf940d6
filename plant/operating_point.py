"""Steady states (operating points) of a symbolic model.

The steady state solves f(x, u, p) = 0 by Newton's method with the exact AD Jacobian,
started from the model's guess (magnets centred, flux of the centred circuit). If the
plain iteration fails, the fallbacks of :func:`plant.newton.solve_with_fallbacks` run
before the finder gives up: continuation in the source voltage from a tenth of its
value, the Newton homotopy, and continuation in speed from a solved neighbour at a
higher speed (e.g. the low-speed steady states of the four-magnet lever model, where the
steep friction characteristic puts the root far from the centred guess). A steady
state whose Jacobian is (numerically) singular is rejected: there the
implicit-function theorem does not guarantee a unique steady state nearby.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plant.errors import SteadyStateError
from plant.newton import damped_newton, solve_with_fallbacks
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel, pack_params

__all__ = ["OperatingPoint", "find_steady_state", "newton_solve"]


@dataclass(frozen=True)
class OperatingPoint:
    """A steady state of a model with its inputs, parameters and outputs.

    Attributes
    ----------
    model_name : str
        Name of the model it belongs to.
    x : numpy.ndarray
        Steady state (SI units, order of ``state_names``).
    u : numpy.ndarray
        Inputs (V).
    p : numpy.ndarray
        Packed parameter vector.
    params : BrakeParams
        The parameter set.
    state_names : tuple of str
        Names of the states.
    outputs : dict of str to float
        Output values at the steady state.
    residual : float
        Max-norm of f(x, u, p) at the solution.
    iterations : int
        Newton iterations used.
    """

    model_name: str
    x: np.ndarray
    u: np.ndarray
    p: np.ndarray
    params: BrakeParams
    state_names: tuple[str, ...]
    outputs: dict[str, float] = field(default_factory=dict)
    residual: float = 0.0
    iterations: int = 0

    def state(self, name: str) -> float:
        """Value of the named state."""
        return float(self.x[self.state_names.index(name)])

    def as_dict(self) -> dict[str, float]:
        """States as a name -> value dict."""
        return dict(zip(self.state_names, self.x.tolist(), strict=True))


def newton_solve(model: SymbolicModel, x0, u, p, tol: float = 1e-13, max_iter: int = 60):
    """Damped Newton iteration on f(x, u, p) = 0 (:func:`plant.newton.damped_newton`
    with its step criterion).

    Returns
    -------
    x : numpy.ndarray
        The last iterate.
    iterations : int
        Iterations used.
    converged : bool
        Whether the step tolerance was reached with a finite state.
    """
    r = damped_newton(model, x0, u, p, step_tol=tol, max_iter=max_iter)
    return r.x, r.iterations, r.converged


def find_steady_state(
    model: SymbolicModel,
    params: BrakeParams,
    u: float | np.ndarray | None = None,
    x0: np.ndarray | None = None,
    cond_max: float = 1e12,
) -> OperatingPoint:
    """Find the steady state of ``model`` for ``params``.

    Parameters
    ----------
    model : SymbolicModel
        The model.
    params : BrakeParams
        Parameters; ``params.u_src`` is the input unless ``u`` is given.
    u : float or array, optional
        Input value(s) (V).
    x0 : array, optional
        Start of the Newton iteration (default: the model's guess).
    cond_max : float
        Largest accepted condition number of the Jacobian at the solution.

    Returns
    -------
    OperatingPoint

    Raises
    ------
    SteadyStateError
        If no steady state is found, or the Jacobian there is singular (not unique nearby);
        at once for ``v = 0`` with ``v_eps = 0`` (the friction direction is undefined).

    Notes
    -----
    A model whose ``info.steady_state`` is a callable ``(model, params, u=, x0=)
    -> OperatingPoint`` is solved by it (the four-magnet frame model: residual-based
    Newton with continuation, :func:`plant.frame.steady.frame_steady_state`).
    """
    if params.v == 0.0 and params.v_eps == 0.0:
        # mu F_N v_x/|v| is 0/0 at rest: the Coulomb friction direction (3.6)/(3.7) is
        # undefined, so no steady state exists without the regularisation
        raise SteadyStateError(
            f"no steady state of model {model.name!r} at v = 0 km/h with v_eps = 0 m/s: the "
            "friction direction (3.6)/(3.7) is undefined at standstill; use a speed > 0 or "
            "the regularisation v_eps > 0 (e.g. --set v_eps=0.05)")
    custom = model.info.steady_state
    if custom is not None:  # model families with their own solver (four-magnet frame)
        return custom(model, params, u=u, x0=x0)
    p = pack_params(params)
    u_vec = np.atleast_1d(np.asarray(params.u_src if u is None else u, dtype=float))
    if x0 is None:
        x0 = np.asarray(model.guess_fn(u_vec, p)).ravel()
    r, _method = solve_with_fallbacks(
        model, np.asarray(x0, dtype=float), u_vec, p,
        lambda xs, uu, pp: damped_newton(model, xs, uu, pp))
    x, its, ok = r.x, r.iterations, r.converged
    fx = np.asarray(model.f(x, u_vec, p)).ravel()
    if not ok or not np.all(np.isfinite(x)):
        raise SteadyStateError(
            f"no steady state of model {model.name!r} found for u = {u_vec.tolist()} "
            f"(Newton, voltage and speed continuation and the Newton homotopy failed; last "
            f"residual {np.abs(fx).max():.3g})"
        )
    J = np.asarray(model.f_and_dfdx(x, u_vec, p)[1])
    cond = np.linalg.cond(J)
    if not np.isfinite(cond) or cond > cond_max:
        raise SteadyStateError(
            f"the steady state of model {model.name!r} found at x = {x.tolist()} has a "
            f"singular Jacobian (condition number {cond:.3g} > {cond_max:.3g}); it is not "
            "unique nearby (fold of the steady-state branch)"
        )
    return OperatingPoint(
        model_name=model.name, x=x, u=u_vec, p=p, params=params,
        state_names=model.state_names, outputs=model.output_values(x, u_vec, p),
        residual=float(np.abs(fx).max()), iterations=its,
    )
