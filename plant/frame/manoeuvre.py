"""Braking manoeuvres of the four-magnet frame model (thesis 5.3, Figs. 5.5/5.6, 6.10).

The brake starts in its braking steady state at the initial speed (contacts settled,
flux built up; the thesis' activation transient 0–0.5 s is not repeated), nudged along the
2nd asymmetric mode, and the prescribed speed ramps linearly to standstill (thesis:
43.2 km/h → 0 in 7.5 s). μ follows μ(v) of the model's friction law through the scheduled
``v``. Integrated by :mod:`plant.simulate` (CVODES BDF with the exact AD Jacobian).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant.frame.analysis import frame_modes, frame_steady_state
from plant.params import BrakeParams
from plant.schedules import ramp_to_zero
from plant.simulate import SimResult, Simulator
from plant.symbolic import SymbolicModel
from plant.units import kmh_to_ms

__all__ = ["ManoeuvreSummary", "braking_manoeuvre", "summarise"]


@dataclass(frozen=True)
class ManoeuvreSummary:
    """Key numbers of a braking run.

    Attributes
    ----------
    stop_contact_losses : dict of str to int
        Number of times F_B at stop A / C dropped below 1 % of its steady value while the
        vehicle moves (v > 1 km/h).
    fb_pp_kN : dict of str to float
        Peak-to-peak F_B_A (kN) in the speed bands ``>30``, ``15-25``, ``<10`` km/h.
    lr_correlation : float
        Correlation of the F_B_A and F_B_C fluctuations in the 15–25 km/h band
        (−1 = asymmetric, left against right).
    wall_s : float
        Wall-clock time of the integration (s).
    """

    stop_contact_losses: dict[str, int]
    fb_pp_kN: dict[str, float]
    lr_correlation: float
    wall_s: float


def braking_manoeuvre(
    model: SymbolicModel,
    params: BrakeParams,
    v0_kmh: float = 43.2,
    t_stop: float = 7.5,
    t_end: float = 8.0,
    nudge_m: float = 1e-4,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    dt_out: float = 1e-3,
) -> tuple[SimResult, ManoeuvreSummary]:
    """Simulate a braking run with prescribed speed ramp v0 → 0 at ``t_stop``.

    Parameters
    ----------
    model : SymbolicModel
        A ``four-magnet`` model (prescribed speed, no vehicle DoF).
    params : BrakeParams
        Parameters (``v`` is scheduled).
    v0_kmh : float
        Initial speed (km/h). Thesis: 43.2.
    t_stop, t_end : float
        Standstill time and end of the run (s).
    nudge_m : float
        Initial lateral amplitude at A1 along the asym2 mode shape (m).
    rtol, atol : float
        CVODES tolerances.
    dt_out : float
        Output interval (s).
    """
    v0 = kmh_to_ms(v0_kmh)
    op = frame_steady_state(model, params.replace(v=v0))
    x0 = op.x.copy()
    modes_A = np.asarray(model.jacobians(op.x, op.u, op.p)[0])
    lam, V = np.linalg.eig(modes_A)
    labelled = {m.label: m for m in frame_modes(model, op, A=modes_A)}
    target = labelled.get("asym2")
    if target is not None and nudge_m > 0:
        k = int(np.argmin(np.abs(lam - complex(target.re, target.im))))
        vec = V[:, k]
        nq = model.info["n_q"]
        yA1 = model.info["maps"]["A1"][1] @ vec[:nq]
        vec = (vec * np.conj(yA1) / abs(yA1)).real
        x0[: 2 * nq] += nudge_m * vec[: 2 * nq] / abs(model.info["maps"]["A1"][1] @ vec[:nq])
    sim = Simulator(model, params, param_schedules={"v": ramp_to_zero(v0, v0 / t_stop)},
                    rtol=rtol, atol=atol)
    res = sim.run(t_end, x0, dt_out=dt_out)
    return res, summarise(res, op.outputs)


def summarise(res: SimResult, steady: dict) -> ManoeuvreSummary:
    """Stop-contact losses, band amplitudes and left/right phase of a braking run.

    Parameters
    ----------
    res : SimResult
        Run with the scheduled ``v`` and the outputs ``F_B_A``, ``F_B_C``.
    steady : dict
        Outputs of the initial steady state (its ``F_B_A``/``F_B_C`` set the 1 % threshold
        of a stop-contact loss).
    """
    t = res.t
    v_kmh = np.clip(3.6 * (res["v"] if "v" in res.columns else 0 * t), 0, None)
    losses = {}
    for s in ("A", "C"):
        fb = res[f"F_B_{s}"]
        low = fb < 0.01 * steady[f"F_B_{s}"]
        moving = v_kmh[1:] > 1.0  # at standstill friction, hence F_B, vanishes anyway
        losses[s] = int(np.count_nonzero(low[1:] & ~low[:-1] & moving))
    bands = {">30": v_kmh > 30, "15-25": (v_kmh >= 15) & (v_kmh <= 25),
             "<10": (v_kmh < 10) & (v_kmh > 0.5)}
    fa, fc = res["F_B_A"], res["F_B_C"]
    pp = {k: float(np.ptp(fa[m]) / 1e3) if np.any(m) else float("nan") for k, m in bands.items()}
    m = bands["15-25"]
    if np.count_nonzero(m) > 10:
        da, dc = fa[m] - np.mean(fa[m]), fc[m] - np.mean(fc[m])
        den = np.sqrt(np.sum(da**2) * np.sum(dc**2))
        corr = float(np.sum(da * dc) / den) if den > 0 else float("nan")
    else:
        corr = float("nan")
    return ManoeuvreSummary(losses, pp, corr, float(res.info.get("wall_s", float("nan"))))
