"""Steady states (operating points) of a symbolic model.

The steady state solves f(x, u, p) = 0 by Newton's method with the exact AD Jacobian,
started from the model's guess (magnets centred, flux of the centred circuit). If the
plain iteration fails, the source voltage is ramped up from a small value
(continuation). A steady state whose Jacobian is (numerically) singular is rejected:
there the implicit-function theorem does not guarantee a unique steady state nearby.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plant.errors import SteadyStateError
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
    """Damped Newton iteration on f(x, u, p) = 0.

    Parameters
    ----------
    model : SymbolicModel
        The model.
    x0, u, p : array_like
        Start, inputs and packed parameters.
    tol : float
        Relative step tolerance (a step smaller than ``tol`` times the state scale ends
        the iteration).
    max_iter : int
        Maximum number of iterations.

    Returns
    -------
    x : numpy.ndarray
        The solution.
    iterations : int
        Iterations used.
    converged : bool
        Whether the step tolerance was reached with a finite state.
    """
    x = np.asarray(x0, dtype=float).copy()
    scale = np.maximum(np.abs(x), 1e-12)
    for k in range(1, max_iter + 1):
        fx, J = (np.asarray(v) for v in model.f_and_dfdx(x, u, p))
        fx = fx.ravel()
        try:
            step = np.linalg.solve(J, fx)
        except np.linalg.LinAlgError:
            return x, k, False
        lam = 1.0
        norm0 = np.linalg.norm(fx)
        while lam > 1e-4:
            x_new = x - lam * step
            f_new = np.asarray(model.f(x_new, u, p)).ravel()
            if np.all(np.isfinite(f_new)) and np.linalg.norm(f_new) <= (1 - 1e-4 * lam) * norm0:
                break
            lam *= 0.5
        x = x_new
        scale = np.maximum(scale, np.abs(x))
        if np.all(np.abs(lam * step) <= tol * np.maximum(scale, 1e-300)):
            return x, k, bool(np.all(np.isfinite(x)))
    return x, max_iter, False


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
        If no steady state is found, or the Jacobian there is singular (not unique nearby).

    Notes
    -----
    A model whose ``info`` holds a ``"steady_state"`` callable ``(model, params, u=, x0=)
    -> OperatingPoint`` is solved by it (the four-magnet frame model: residual-based
    Newton with continuation, :func:`plant.frame.steady.frame_steady_state`).
    """
    custom = model.info.get("steady_state")
    if custom is not None:  # model families with their own solver (four-magnet frame)
        return custom(model, params, u=u, x0=x0)
    p = pack_params(params)
    u_vec = np.atleast_1d(np.asarray(params.u_src if u is None else u, dtype=float))
    if x0 is None:
        x0 = np.asarray(model.guess_fn(u_vec, p)).ravel()
    x, its, ok = newton_solve(model, x0, u_vec, p)
    if not ok:
        # Continuation in the source voltage from a tenth of its value.
        x = np.asarray(x0, dtype=float)
        for frac in np.linspace(0.1, 1.0, 10):
            x0_k = np.asarray(model.guess_fn(frac * u_vec, p)).ravel() if frac == 0.1 else x
            x, k, ok = newton_solve(model, x0_k, frac * u_vec, p)
            its += k
            if not ok:
                break
    fx = np.asarray(model.f(x, u_vec, p)).ravel()
    if not ok or not np.all(np.isfinite(x)):
        raise SteadyStateError(
            f"no steady state of model {model.name!r} found for u = {u_vec.tolist()} "
            f"(Newton and voltage continuation failed; last residual {np.abs(fx).max():.3g})"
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
