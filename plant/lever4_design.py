"""Design sensitivities of the four-magnet lever model: exact gradients for optimisation.

The passive design optimisation over an operating envelope (docs/envelope.md) needs the
steady-state brake force and the eigenvalues of the linearisation as smooth functions of
continuous design variables, with their derivatives. This module builds the *same*
four-magnet lever model as :func:`plant.lever4.four_magnet_lever_model` (one builder,
:func:`plant.lever.build_lever_model`), but with the design factors as casadi symbols
instead of numbers:

====================  ==========================================================  =====
variable              meaning                                                     unit
====================  ==========================================================  =====
``stiffness_factor``  factor on every modal frame stiffness at equal mass (D1)    -
``lever_factor``      factor on the lateral lever ``a`` between stop and rail (D2)  -
``F_cyl``             cylinder force per magnet (Table 5.1: 3000 N)               N
``u_src``             source voltage (Table 5.3: 120 V)                           V
====================  ==========================================================  =====

With theta the design vector, the steady state x*(theta) solves f(x, theta) = 0, and by
the implicit-function theorem dx*/dtheta = -f_x^-1 f_theta. The total derivative of the
system matrix A = f_x(x*, theta) is dA/dtheta = dA/dtheta|_x + dA/dx . dx*/dtheta (second
derivatives by casadi AD), and a simple eigenvalue lambda with right and left
eigenvectors v, w moves by the eigenvector formula

    d lambda / d theta_k = w^H (dA/d theta_k) v / (w^H v).

The spectral abscissa max Re lambda is not differentiable where the largest eigenvalues
swap; :func:`soft_abscissa` is its smooth upper bound (log-sum-exp with sharpness beta,
1/s), exact to within ln(n)/beta.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import overload

import casadi as ca
import numpy as np
import scipy.linalg as sla

from plant.designs import Design, netlist_for
from plant.errors import ModelError, SteadyStateError
from plant.lever import build_lever_model
from plant.lever4 import FOUR_MAGNETS, FrameParams, _options
from plant.modal_frame import ModalFrame
from plant.params import BrakeParams

__all__ = [
    "DESIGN_VARIABLES",
    "DesignPoint",
    "LeverDesignModel",
    "design_of",
    "lever_design_model",
    "soft_abscissa",
    "theta_of",
]

DESIGN_VARIABLES: dict[str, str] = {
    "stiffness_factor": "-",
    "lever_factor": "-",
    "F_cyl": "N",
    "u_src": "V",
}
"""Continuous design variables (name -> SI unit), in the order of the design vector."""


class _SymbolicStiffnessFrame(ModalFrame):
    """A :class:`ModalFrame` whose modal stiffnesses carry a symbolic factor."""

    def __init__(self, base: ModalFrame, factor: ca.SX) -> None:
        self.__dict__.update(base.__dict__)
        self._factor = factor

    def modal_stiffness(self, p):
        return [self._factor * k for k in super().modal_stiffness(p)]


@dataclass(frozen=True)
class DesignPoint:
    """Steady state, brake force and eigenvalues of one envelope point, with gradients.

    Attributes
    ----------
    x : numpy.ndarray
        Steady state.
    F_B : float
        Steady brake force (sum of the four stop forces, N).
    dF_B : numpy.ndarray
        dF_B/dtheta (N per unit of each design variable).
    eigenvalues : numpy.ndarray
        Eigenvalues of the linearisation (1/s).
    d_eigenvalues : numpy.ndarray
        d lambda_i / d theta_k, shape (n, n_theta) (complex).
    min_separation : float
        Smallest distance between two eigenvalues (1/s); the eigenvector formula needs
        simple eigenvalues.
    """

    x: np.ndarray
    F_B: float
    dF_B: np.ndarray
    eigenvalues: np.ndarray
    d_eigenvalues: np.ndarray
    min_separation: float

    @property
    def max_re(self) -> float:
        """Spectral abscissa (1/s)."""
        return float(np.max(self.eigenvalues.real))


@overload
def soft_abscissa(eigenvalues: np.ndarray, d_eigenvalues: np.ndarray,
                  beta: float = ...) -> tuple[float, np.ndarray]: ...


@overload
def soft_abscissa(eigenvalues: np.ndarray, d_eigenvalues: None = None,
                  beta: float = ...) -> tuple[float, None]: ...


def soft_abscissa(eigenvalues: np.ndarray, d_eigenvalues: np.ndarray | None = None,
                  beta: float = 20.0) -> tuple[float, np.ndarray | None]:
    """Smooth upper bound of max Re lambda and its gradient.

    s = max + ln(sum exp(beta (Re lambda_i - max))) / beta, so
    max Re lambda <= s <= max Re lambda + ln(n) / beta.

    Parameters
    ----------
    eigenvalues : array of complex
        Eigenvalues (1/s).
    d_eigenvalues : array, optional
        Their derivatives (n x n_theta).
    beta : float
        Sharpness (s), > 0.

    Returns
    -------
    value : float
        s (1/s).
    gradient : numpy.ndarray or None
        ds/dtheta.
    """
    re = np.asarray(eigenvalues).real
    top = float(np.max(re))
    w = np.exp(beta * (re - top))
    total = float(np.sum(w))
    value = top + math.log(total) / beta
    if d_eigenvalues is None:
        return value, None
    return value, (w / total) @ np.asarray(d_eigenvalues).real


def design_of(name: str, wiring: str, theta: Sequence[float],
              names: Sequence[str] = tuple(DESIGN_VARIABLES)) -> Design:
    """A :class:`plant.designs.Design` with the wiring and the structural factors of theta."""
    vals = dict(zip(names, theta, strict=True))
    return Design(name, f"optimised design ({wiring})", netlist=wiring,
                  stiffness_factor=float(vals.get("stiffness_factor", 1.0)),
                  lever_factor=float(vals.get("lever_factor", 1.0)))


class LeverDesignModel:
    """The four-magnet lever model with symbolic design variables (see module docstring).

    Parameters
    ----------
    wiring : str
        Netlist name (``original``, ``d3``, ``parallel4``) or grouping (``"A+B,C+D"``).
    params : BrakeParams
        Sets the structure (friction law and level, damping convention); the numbers
        enter at evaluation.
    frame : FrameParams, optional
        Frame-only modes (default 8/18/28/40 Hz, ``inphase``).
    """

    def __init__(self, wiring: str, params: BrakeParams, frame: FrameParams | None = None
                 ) -> None:
        self.wiring = wiring
        netlist = netlist_for(Design("tmp", "", netlist=wiring))
        frame = frame or FrameParams()
        theta = ca.SX.sym("theta", len(DESIGN_VARIABLES))
        sf, lf, fcyl, usrc = (theta[k] for k in range(4))

        def scale(P):
            P["a"] = lf * P["a"]
            P["F_cyl"] = fcyl
            return P

        model = build_lever_model(
            "four-magnet-lever", _SymbolicStiffnessFrame(frame.frame(1.0), sf), netlist,
            _options(params, "split"), magnet_names=FOUR_MAGNETS, param_map=scale,
        )
        self.model = model
        x, p = model.x, model.p
        xdot = ca.substitute(model.xdot, model.u, usrc)
        F_B = ca.substitute(model.outputs["F_B"], model.u, usrc)
        A = ca.jacobian(xdot, x)
        vecA = ca.vec(A)
        self.n = model.n_states
        self.n_theta = len(DESIGN_VARIABLES)
        self._res = ca.Function("res", [x, p, theta], [xdot, A])
        self._f = ca.Function("f", [x, p, theta], [xdot])
        self._sens = ca.Function(
            "sens", [x, p, theta],
            [A, ca.jacobian(xdot, theta), ca.jacobian(vecA, x), ca.jacobian(vecA, theta),
             F_B, ca.jacobian(F_B, x), ca.jacobian(F_B, theta)],
        )
        self._guess = ca.Function("guess", [p, theta],
                                  [ca.substitute(model.guess, model.u, usrc)])

    def steady_state(self, p: np.ndarray, theta: np.ndarray, x0: np.ndarray | None = None,
                     tol: float = 1e-11, max_iter: int = 60) -> np.ndarray:
        """Steady state at packed parameters ``p`` and design ``theta`` (damped Newton).

        Raises
        ------
        SteadyStateError
            If Newton does not converge from ``x0`` nor from the model's guess.
        """
        starts = ([x0] if x0 is not None else []) + [np.asarray(self._guess(p, theta)).ravel()]
        for start in starts:
            x = np.asarray(start, float).copy()
            for _ in range(max_iter):
                fx, J = (np.asarray(v) for v in self._res(x, p, theta))
                fx = fx.ravel()
                try:
                    step = np.linalg.solve(J, fx)
                except np.linalg.LinAlgError:
                    break
                if np.all(np.abs(step) <= tol * np.maximum(np.abs(x), 1e-6)):
                    return x - step
                lam, n0 = 1.0, np.linalg.norm(fx)
                while lam > 1e-4:
                    xn = x - lam * step
                    fn = np.asarray(self._f(xn, p, theta)).ravel()
                    if np.all(np.isfinite(fn)) and np.linalg.norm(fn) <= (1 - 1e-4 * lam) * n0:
                        break
                    lam *= 0.5
                x = xn
                if np.all(np.abs(lam * step) <= 1e-3 * tol * np.maximum(np.abs(x), 1e-6)):
                    return x
        raise SteadyStateError(
            f"no steady state of the four-magnet lever ({self.wiring}) at design "
            f"{dict(zip(DESIGN_VARIABLES, np.round(theta, 6).tolist()))}")

    def evaluate(self, p: np.ndarray, theta: np.ndarray, x0: np.ndarray | None = None,
                 gradient: bool = True) -> DesignPoint:
        """Steady state, brake force, eigenvalues and (optionally) their exact gradients."""
        theta = np.asarray(theta, float)
        x = self.steady_state(p, theta, x0)
        A, f_t, dA_x, dA_t, F_B, dFB_x, dFB_t = (np.asarray(v) for v in
                                                 self._sens(x, p, theta))
        n, nt = self.n, self.n_theta
        if gradient:
            lam, W, V = sla.eig(A, left=True, right=True)
        else:
            lam = np.linalg.eigvals(A)
        diff = np.abs(lam[:, None] - lam[None, :]) + np.diag(np.full(n, np.inf))
        sep = float(np.min(diff))
        if not gradient:
            return DesignPoint(x, float(F_B.item()), np.full(nt, np.nan), lam,
                               np.full((n, nt), np.nan), sep)
        dx = -np.linalg.solve(A, f_t)                          # n x nt
        dvecA = dA_t + dA_x @ dx                                # n^2 x nt (column-major)
        dA = dvecA.reshape(n, n, nt, order="F")
        num = np.einsum("ik,ijt,jk->kt", W.conj(), dA, V)
        den = np.einsum("ik,ik->k", W.conj(), V)
        dlam = num / den[:, None]
        dFB = (dFB_t + dFB_x @ dx).ravel()
        return DesignPoint(x, float(F_B.item()), dFB, lam, dlam, sep)


@lru_cache(maxsize=32)
def lever_design_model(wiring: str, friction_law: str, mu_level: str,
                       damping_convention: str = "printed") -> LeverDesignModel:
    """Cached :class:`LeverDesignModel` per wiring and structure."""
    params = BrakeParams().replace(friction_law=friction_law, mu_level=mu_level,
                                   damping_convention=damping_convention)
    try:
        return LeverDesignModel(wiring, params)
    except ModelError:
        raise
    except Exception as exc:  # pragma: no cover - casadi build errors
        raise ModelError(f"cannot build the design model for wiring {wiring!r}: {exc}") from exc


def theta_of(params: BrakeParams, stiffness_factor: float = 1.0,
             lever_factor: float = 1.0) -> np.ndarray:
    """Design vector of a parameter set (its F_cyl and u_src) and two factors."""
    return np.array([stiffness_factor, lever_factor, params.F_cyl, params.u_src], float)
