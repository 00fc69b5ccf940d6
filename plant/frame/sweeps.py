"""Parameter sweeps of the ``four-magnet`` frame model: steady states and modes along
speed (Fig. 5.3), contact status over mu_G and e_z (Fig. 5.1, Table 5.2), forces of the
passive designs along speed (Figs. 6.3/6.4)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from plant.errors import SteadyStateError
from plant.frame.linear_modes import frame_modes
from plant.frame.steady import contacts, frame_steady_state
from plant.operating_point import OperatingPoint
from plant.params import BrakeParams
from plant.progress import ProgressFn, report
from plant.symbolic import SymbolicModel
from plant.units import ms_to_kmh

__all__ = ["contact_sweep", "continued_steady_state", "design_forces", "speed_sweep"]


def continued_steady_state(model: SymbolicModel, params: BrakeParams, v: float,
                           x: np.ndarray | None, prev: BrakeParams | None, depth: int = 0
                           ) -> OperatingPoint:
    """Steady state at speed ``v`` (m/s) warm-started from ``prev`` (solved, state ``x``).

    The one continuation along speed of every frame sweep: a step that is too long for
    the solver (a contact closing or opening between the two speeds) is halved, up to 4
    times, continuing through the midpoints.
    """
    pv = params.replace(v=float(v))
    try:
        return frame_steady_state(model, pv, x0=x, path=(prev,) if prev is not None else ())
    except SteadyStateError:
        if prev is None or depth >= 4:
            raise
    mid = 0.5 * (float(prev.v) + float(v))
    op_mid = continued_steady_state(model, params, mid, x, prev, depth + 1)
    return continued_steady_state(model, params, v, op_mid.x, params.replace(v=mid), depth + 1)


def speed_sweep(
    model: SymbolicModel,
    params: BrakeParams,
    speeds: Sequence[float],
    progress: ProgressFn | None = None,
) -> list[dict]:
    """Steady states and labelled modes along decreasing speeds (Fig. 5.3).

    The friction coefficient follows μ(v) of the model's law at every speed. Each steady
    state is warm-started from the previous speed (continuation).

    Returns
    -------
    list of dict
        Per speed: ``v`` (m/s), ``mu`` (at A1), ``modes`` (list of FrameMode),
        ``contacts`` (:func:`contacts`), ``outputs`` (subset: F_B, F_B_A, F_B_C,
        F_N_total).
    """
    rows = []
    x = None
    prev = None
    for k, v in enumerate(speeds):
        pv = params.replace(v=float(v))
        op = continued_steady_state(model, params, float(v), x, prev)
        x, prev = op.x, pv
        o = op.outputs
        rows.append({
            "v": float(v), "mu": float(o["mu_A1"]), "modes": frame_modes(model, op),
            "contacts": contacts(op),
            "outputs": {n: float(o[n]) for n in ("F_B", "F_B_A", "F_B_C", "F_N_total")},
        })
        report(progress, k + 1, len(speeds), f"{ms_to_kmh(float(v)):g} km/h")
    return rows


def contact_sweep(
    model: SymbolicModel,
    params: BrakeParams,
    mu_values: Iterable[float],
    e_z_values: Iterable[float],
) -> list[dict]:
    """Contact status over μ̃_G and e_z (Fig. 5.1, Table 5.2); linear friction law.

    Each e_z row starts from rest (brake lowered onto the rail with the welding present,
    contacts closed, see :func:`frame_steady_state`) at the first μ̃_G and continues along
    μ̃_G (friction rising during braking). With a large welding the magnets can rest on
    either endpiece (j1 or j2) plus jZG; the branch found is the one reached this way.

    Returns
    -------
    list of dict
        ``mu_G``, ``e_z`` (m), ``n_closed_left`` (contacts closed on A, B; −1 where no
        steady state was found), ``closed`` (names), ``F_N_L`` (N), ``F_N`` per contact,
        ``converged``.
    """
    rows = []
    for ez in e_z_values:
        x = None
        for mu in mu_values:
            pv = params.replace(mu_G=float(mu), k_mu=0.0, e_z=float(ez))
            try:
                op = frame_steady_state(model, pv, x0=x)
            except SteadyStateError:
                try:  # restart from rest
                    op = frame_steady_state(model, pv)
                except SteadyStateError:
                    rows.append({"mu_G": float(mu), "e_z": float(ez), "n_closed_left": -1,
                                 "closed": [], "F_N_L": float("nan"), "F_N": {},
                                 "converged": False})
                    continue
            x = op.x
            c = contacts(op)
            closed = [n for n, d in c.items() if d["closed"]]
            rows.append({
                "mu_G": float(mu), "e_z": float(ez),
                "n_closed_left": sum(1 for n in closed if n[0] in "AB"),
                "closed": closed, "F_N_L": float(op.outputs["F_N_L"]),
                "F_N": {n: d["F_N"] for n, d in c.items()}, "converged": True,
            })
    return rows


def design_forces(
    models: dict[str, SymbolicModel],
    params: BrakeParams,
    speeds: Sequence[float],
    e_z: float,
) -> dict[str, list[dict]]:
    """Normal and brake forces per design along speed at one e_z (Figs. 6.3/6.4).

    Returns
    -------
    dict
        Design name -> rows with ``v``, ``F_N_total``, ``F_B`` and ``F_B_rel`` (F_B
        relative to the original design at the same speed; needs ``"original"``).
    """
    out: dict[str, list[dict]] = {}
    for name, model in models.items():
        rows, x, prev = [], None, None
        p_ez = params.replace(e_z=float(e_z))
        for v in speeds:
            op = continued_steady_state(model, p_ez, float(v), x, prev)
            x, prev = op.x, p_ez.replace(v=float(v))
            rows.append({"v": float(v), "F_N_total": float(op.outputs["F_N_total"]),
                         "F_B": float(op.outputs["F_B"])})
        out[name] = rows
    if "original" in out:
        for rows in out.values():
            for r, r0 in zip(rows, out["original"]):
                r["F_B_rel"] = r["F_B"] / r0["F_B"]
    return out
