"""Linear closed-loop analysis of a designed controller on a linearised plant.

:func:`controller_lti` gives any harness controller's discrete linear form,
:func:`closed_loop_matrix` closes it on the zero-order-hold plant,
:func:`closed_loop_max_re` scans the closed-loop max Re(lambda) along mu(v).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from controllers.baselines import NominalInput
from controllers.linear_plant import LinearPlant
from controllers.lqr import StateFeedback, discretize
from controllers.observer import LQGController
from controllers.scheduling import ScheduledController, plants_along_speed
from controllers.washout import Washout
from plant.errors import ModelError
from plant.params import BrakeParams
from plant.sensors import MeasuredController
from plant.symbolic import SymbolicModel

__all__ = [
    "closed_loop_eigenvalues_s",
    "closed_loop_matrix",
    "closed_loop_max_re",
    "controller_lti",
]


def controller_lti(ctrl, plant: LinearPlant, sample_time: float):
    """Discrete linear form of ``ctrl`` from measured deviations to input deviations.

    Returns ``(Ac, Bc, Cc, Dc, measurements, controlled)`` with
    xc+ = Ac xc + Bc dy, du_controlled = Cc xc + Dc dy, at ``plant``'s speed (for a
    scheduled controller the gains there).
    """
    if isinstance(ctrl, MeasuredController):
        ctrl = ctrl.controller
    if isinstance(ctrl, Washout):
        Ac, Bc, Cc, Dc, meas, ctl = controller_lti(ctrl.controller, plant, sample_time)
        return (*ctrl.lti((Ac, Bc, Cc, Dc)), meas, ctl)
    e = np.zeros((0, 0))
    if isinstance(ctrl, NominalInput):
        return e, np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 0)), (), ()
    if isinstance(ctrl, StateFeedback):
        return (e, np.zeros((0, len(ctrl.measurements))), np.zeros((len(ctrl.controlled), 0)),
                -ctrl.K, ctrl.measurements, ctrl.controlled)
    if isinstance(ctrl, ScheduledController):
        K, _, _ = ctrl.gains_at(plant.params.v)
        return (e, np.zeros((0, len(ctrl.state_names))), np.zeros((len(ctrl.controlled), 0)),
                -K, ctrl.state_names, ctrl.controlled)
    if isinstance(ctrl, LQGController):
        kd = ctrl.kalman
        Bc_ = kd.B[:, list(ctrl.controlled)]
        n = kd.F.shape[0]
        Fk = kd.F - Bc_ @ ctrl.K
        IMH = np.eye(n) - kd.M @ kd.H
        return (Fk @ IMH, Fk @ kd.M, -ctrl.K @ IMH, -ctrl.K @ kd.M, kd.measurements,
                ctrl.controlled)
    if getattr(ctrl, "kind", None) == "mpc":  # its unconstrained law
        return (e, np.zeros((0, len(ctrl.measurements))), np.zeros((len(ctrl.controlled), 0)),
                -ctrl.K, ctrl.measurements, ctrl.controlled)
    if hasattr(ctrl, "lti_at"):  # e.g. a residual policy: its form at the plant's speed
        return ctrl.lti_at(float(plant.params.v))
    if hasattr(ctrl, "G"):
        return (e, np.zeros((0, len(ctrl.measurements))), np.zeros((len(ctrl.controlled), 0)),
                ctrl.G, ctrl.measurements, ctrl.controlled)
    raise ModelError(f"no linear form for controller {type(ctrl).__name__}")


def closed_loop_matrix(ctrl, plant: LinearPlant, sample_time: float = 1e-3) -> np.ndarray:
    """Discrete closed-loop system matrix of ``ctrl`` on the linearised ``plant``.

    The plant is discretised with a zero-order hold of ``sample_time`` (s) and closed
    with :func:`controller_lti`; the state is the plant state followed by the
    controller's own state (the observer of an LQG controller). Its eigenvalues ``z``
    map to the s-plane as ``log(z) / sample_time`` (1/s).
    """
    A, B, C = (np.asarray(m) for m in (plant.sys.A, plant.sys.B, plant.sys.C))
    Ad, Bd = discretize(A, B, sample_time)
    Ac, Bc, Cc, Dc, meas, ctl = controller_lti(ctrl, plant, sample_time)
    if not ctl:
        return Ad
    n = A.shape[0]
    Cy = C[[plant.output_names.index(m) for m in meas]]
    Bu = Bd[:, list(ctl)]
    nc = Ac.shape[0]
    Acl = np.zeros((n + nc, n + nc))
    Acl[:n, :n] = Ad + Bu @ Dc @ Cy
    Acl[:n, n:] = Bu @ Cc
    Acl[n:, :n] = Bc @ Cy
    Acl[n:, n:] = Ac
    return Acl


def closed_loop_eigenvalues_s(ctrl, plant: LinearPlant, sample_time: float = 1e-3
                              ) -> np.ndarray:
    """Closed-loop eigenvalues (1/s, s-plane) of ``ctrl`` on ``plant`` (see
    :func:`closed_loop_matrix`)."""
    z = np.linalg.eigvals(closed_loop_matrix(ctrl, plant, sample_time)).astype(complex)
    return np.log(z) / sample_time


def closed_loop_max_re(ctrl, model: SymbolicModel, params: BrakeParams,
                       v_kmh: Sequence[float] = (5, 10, 15, 20, 25, 30, 40, 50, 60, 70),
                       mu_level: str = "mean", sample_time: float = 1e-3) -> dict[str, Any]:
    """Closed-loop max Re(lambda) (1/s) of ``ctrl`` on ``model`` along mu(v).

    The plant is linearised at each speed on the fit level ``mu_level`` (the friction
    law of ``params`` kept: the linear law takes mu and k_mu from the fit there; on the
    frame the steady state is continued from the previous speed, so give the speeds in
    order, lowest first, where friction selects the outward-endpiece branch) and
    closed with :func:`closed_loop_matrix` (zero-order hold, eigenvalues mapped to the
    s-plane by log z / T).
    """
    out_v, out_re, out_ol = [], [], []
    for vk, lp in plants_along_speed(model, params, v_kmh, mu_level):
        out_v.append(vk)
        out_re.append(float(closed_loop_eigenvalues_s(ctrl, lp, sample_time).real.max()))
        out_ol.append(float(np.linalg.eigvals(np.asarray(lp.sys.A)).real.max()))
    re = np.array(out_re)
    return {"v_kmh": out_v, "max_re": out_re, "open_loop_max_re": out_ol,
            "max_re_overall": float(re.max()),
            "unstable_v_kmh": [v for v, r in zip(out_v, out_re) if r > 0]}
