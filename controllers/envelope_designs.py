"""Harness factories of the envelope controllers (``robust-*``, ``mpc-pressure``).

The evaluation harness (controllers/evaluation.py) designs every controller from the
linearised plant at its design point (20 km/h, mean mu; e_z = 0.47 mm on the frame).
These factories add what the envelope designs need beyond that point:

- ``robust-pressure`` / ``robust-both``: the multi-model state feedback of
  :func:`controllers.robust.design_multimodel` over :data:`ROBUST_SPEEDS_KMH` x the three
  mu levels (x :data:`ROBUST_E_Z_MM` on the frame), margin :data:`ROBUST_MARGIN`,
  starting from the discrete LQR of the same inputs. Designing it linearises the whole
  grid (on the frame 90 points, about 30 s of CPU) and then optimises (up to minutes).
- ``hinf-pressure`` / ``hinf-both``: the H-infinity state feedback of
  :func:`controllers.hinf.design_hinf` (LQR weights, disturbance along the envelope's
  uncertainty directions), the least aggressive gain that meets the same margin on the
  same grid.
- ``mpc-pressure``: :func:`controllers.mpc.design_mpc` with the plant's valve limits.
"""

from __future__ import annotations

from controllers.linear_plant import LinearPlant
from controllers.lqr import design_lqr
from plant.model_info import is_frame
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel

__all__ = ["ROBUST_E_Z_MM", "ROBUST_MARGIN", "ROBUST_SPEEDS_KMH", "hinf_factory",
           "mpc_factory", "robust_factory"]

ROBUST_SPEEDS_KMH: tuple[float, ...] = (5.0, 10.0, 20.0, 30.0, 50.0, 70.0)
"""Speeds (km/h) of the robust design grid (the harness' speed-range check is 5-70)."""

ROBUST_E_Z_MM: tuple[float, ...] = (0.0, 0.47, 0.6, 0.8, 1.0)
"""Pick-up welding offsets (mm) of the robust design grid on the frame."""

ROBUST_MARGIN = 0.3
"""Required margin (1/s) of the robust design: max Re lambda <= -0.3 on the grid."""


def robust_factory(inputs: str):
    """Factory ``(lp, model, p_design, Ts) -> StateFeedback`` of ``robust-<inputs>``."""

    def make(lp: LinearPlant, model: SymbolicModel, p: BrakeParams, Ts: float):
        from controllers.robust import design_multimodel, envelope_plants

        nominal = design_lqr(lp, inputs, sample_time=Ts, margins=False)
        frame = is_frame(model)
        grid = envelope_plants(model, p, ROBUST_SPEEDS_KMH, ("high", "mean", "low"),
                               ROBUST_E_Z_MM if frame else None, sample_time=Ts)
        return design_multimodel(nominal, grid, margin=ROBUST_MARGIN,
                                 name=f"robust-{inputs}")

    return make


def hinf_factory(inputs: str):
    """Factory ``(lp, model, p_design, Ts) -> StateFeedback`` of ``hinf-<inputs>``.

    :func:`controllers.hinf.design_hinf` from the discrete LQR of the same inputs at the
    design point, with the uncertainty directions and the grid check of ``robust-*``
    (:data:`ROBUST_SPEEDS_KMH` x three mu levels [x :data:`ROBUST_E_Z_MM`]).
    """

    def make(lp: LinearPlant, model: SymbolicModel, p: BrakeParams, Ts: float):
        from controllers.hinf import design_hinf
        from controllers.robust import envelope_plants

        nominal = design_lqr(lp, inputs, sample_time=Ts, margins=False)
        grid = envelope_plants(model, p, ROBUST_SPEEDS_KMH, ("high", "mean", "low"),
                               ROBUST_E_Z_MM if is_frame(model) else None, sample_time=Ts)
        return design_hinf(nominal, lp, grid, margin=ROBUST_MARGIN, name=f"hinf-{inputs}")

    return make


def mpc_factory(lp: LinearPlant, model: SymbolicModel, p: BrakeParams, Ts: float):
    """Factory of ``mpc-pressure`` (every pressure command, the plant's valve limits)."""
    from controllers.mpc import design_mpc

    return design_mpc(lp, "pressure", sample_time=Ts)
