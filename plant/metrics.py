"""The metric set of docs/model_notes.md on any simulation result, open or closed loop.

One function, :func:`run_metrics`, evaluates a :class:`~plant.simulate.SimResult` over a
time window; the braking scenarios (plant/scenarios.py) and the active-control harness
(controllers/evaluation.py) share it and the building blocks it reuses from
plant/scenarios.py (:func:`~plant.scenarios.vibration`,
:func:`~plant.scenarios.equivalent_brake_force`).

Definitions (SI, keys of the returned dict):

- ``F_B_vib_rms``, ``F_B_vib_pp`` (N): RMS and peak-to-peak of the vibration part of the
  stop force (F_B minus its centred 0.2 s moving average, 5 periods at 25 Hz); on models
  with several magnets the largest over the per-magnet stop forces ``F_B_<m>`` (the
  thesis measures F_B,A,x and F_B,C,x separately; in an asymmetric mode the total
  cancels);
- ``F_B_eq`` (N): equivalent brake force (1.17)-(1.19), int F_B v dt / int v dt (the
  mean brake force at constant speed);
- ``F_B_mean`` (N): plain time mean;
- ``stop_contact_lost_s`` (s): time in the window during which the stop lost contact.
  The lever models have no stop element: the force the joint transmits to the bogie in
  x is F_B (per magnet ``F_B_<m>``); a mechanical stop can only push, so contact is lost
  where any magnet's joint force is negative (below ``contact_threshold``: the frame
  model's stops ``F_B_A``, ``F_B_C`` use 1 % of their steady force);
- ``stopping_distance_m`` (m): distance of a uniformly decelerated stop from the
  window's initial speed v_0 with the equivalent deceleration a_eq = F_B_eq / m_vcl,
  s = v_0^2 / (2 a_eq), with ``m_vcl`` the vehicle mass braked per magnet (default
  1800 kg: the Table 4.1 steady brake force of 2.9 kN then gives the 1.6 m/s^2 of the
  thesis' 43.2 -> 0 km/h manoeuvre in 7.5 s). The speed in the simulation is prescribed
  (rheonomic); this is the distance the brake force that run produced would give;
- ``u_rms``, ``u_min``, ``u_max`` (V): of the voltage command (``u_cmd`` or ``u_src``;
  over all per-loop commands ``u_cmd_<loop>`` of a model with one converter per loop);
  ``du_rms`` (V): RMS of its deviation from ``u_nominal``;
- ``p_rms_bar``, ``dp_rms_bar`` (bar): the same for the pressure command(s), if any
  (RMS over all cylinders);
- ``saturated_s`` (s): time during which any command lies outside its limits;
- ``alpha_amp`` (rad): half the peak-to-peak of the frame deflection(s), largest magnet.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from plant.scenarios import vibration
from plant.simulate import SimResult
from plant.units import BAR

__all__ = ["DEFAULT_VEHICLE_MASS", "METRIC_KEYS", "run_metrics"]

DEFAULT_VEHICLE_MASS = 1800.0
"""Vehicle mass braked per magnet (kg) for ``stopping_distance_m``."""

METRIC_KEYS: tuple[str, ...] = (
    "F_B_vib_rms", "F_B_vib_pp", "F_B_eq", "F_B_mean", "stop_contact_lost_s",
    "stopping_distance_m", "u_rms", "du_rms", "u_min", "u_max", "p_rms_bar", "dp_rms_bar",
    "saturated_s", "alpha_amp",
)
"""Keys of :func:`run_metrics`, in table order."""


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.trapezoid(y, t)) if t.size > 1 else 0.0


def run_metrics(
    res: SimResult,
    t_start: float = 0.0,
    t_end: float | None = None,
    *,
    v: float | np.ndarray | None = None,
    u_nominal: Sequence[float] | None = None,
    u_limits: tuple[Sequence[float], Sequence[float]] | None = None,
    n_magnets: int = 1,
    m_vcl: float = DEFAULT_VEHICLE_MASS,
    contact_threshold: float | Sequence[float] = 0.0,
) -> dict[str, float]:
    """Metrics of ``res`` over ``[t_start, t_end]`` (see the module docstring).

    Parameters
    ----------
    res : SimResult
        A simulation (open or closed loop).
    t_start, t_end : float
        Evaluation window (s); ``t_end`` default the end of the run.
    v : float or array, optional
        Vehicle speed (m/s) if not scheduled in ``res`` (constant-speed runs).
    u_nominal : sequence of float, optional
        Nominal inputs (for the deviations); default the first sample.
    u_limits : (lower, upper), optional
        Input limits for ``saturated_s``; default none (0 s).
    n_magnets : int
        Magnets braking the vehicle mass ``n_magnets * m_vcl``.
    m_vcl : float
        Vehicle mass braked per magnet (kg).
    contact_threshold : float or sequence of float
        Stop force (N, scalar or one per stop force ``F_B_<m>``) below which the stop
        counts as having lost contact. 0 (default) for the lever joints (a stop can only
        push); the frame's smoothed unilateral stops never reach exactly 0, so its
        harness passes 1 % of each steady stop force (as the frame manoeuvre's
        stop-contact-loss count, plant/frame/manoeuvre.py).
    """
    t_end = res.t[-1] if t_end is None else t_end
    k = (res.t >= t_start - 1e-12) & (res.t <= t_end + 1e-12)
    if k.sum() < 2:
        raise ValueError(f"metric window [{t_start}, {t_end}] s holds fewer than 2 samples")
    t = res.t[k]
    fb_all = res["F_B"]
    fb = fb_all[k]
    per_magnet = [n for n in res.output_names if n.startswith("F_B_") and n[4:].isalpha()]
    vibs = [vibration(res.t, res[n])[k] for n in (per_magnet or ["F_B"])]
    vib = max(vibs, key=lambda s: float(np.mean(s**2)))
    if "v" in res.params:
        vv = np.asarray(res.params["v"])[k]
    elif v is not None:
        vv = np.broadcast_to(np.asarray(v, dtype=float), t.shape)
    else:
        raise ValueError("run_metrics needs the speed: schedule 'v' or pass v=")
    dist = _trapz(vv, t)
    F_eq = _trapz(fb * vv, t) / dist if dist > 0 else float(np.mean(fb))
    joint = np.column_stack([res[n][k] for n in per_magnet]) if per_magnet else fb[:, None]
    thr = np.broadcast_to(np.asarray(contact_threshold, dtype=float), joint.shape[1:])
    lost = _trapz(np.any(joint < thr[None, :], axis=1).astype(float), t)
    a_eq = F_eq / (n_magnets * m_vcl)
    v0 = float(vv[0])
    stop = v0**2 / (2 * a_eq) if a_eq > 0 else float("inf")
    out = {
        "F_B_vib_rms": float(np.sqrt(np.mean(vib**2))),
        "F_B_vib_pp": float(np.ptp(vib)),
        "F_B_eq": float(F_eq),
        "F_B_mean": float(np.mean(fb)),
        "stop_contact_lost_s": lost,
        "stopping_distance_m": float(stop),
    }
    names = res.input_names
    U = res.u[k]
    u_nom = np.asarray(U[0] if u_nominal is None else u_nominal, dtype=float)
    volt = [i for i, n in enumerate(names)
            if n in ("u_cmd", "u_src") or n.startswith(("u_cmd_", "u_src_"))]
    pres = [i for i, n in enumerate(names) if n.startswith("p_cmd")]
    nan = float("nan")
    if len(volt) > 1:  # one converter per loop: over all loop commands
        uv = U[:, volt]
        out.update(u_rms=float(np.sqrt(np.mean(uv**2))),
                   du_rms=float(np.sqrt(np.mean((uv - u_nom[volt][None, :]) ** 2))),
                   u_min=float(uv.min()), u_max=float(uv.max()))
    elif volt:
        uv = U[:, volt[0]]
        out.update(u_rms=float(np.sqrt(np.mean(uv**2))),
                   du_rms=float(np.sqrt(np.mean((uv - u_nom[volt[0]]) ** 2))),
                   u_min=float(uv.min()), u_max=float(uv.max()))
    else:
        out.update(u_rms=nan, du_rms=nan, u_min=nan, u_max=nan)
    if pres:
        up = U[:, pres]
        out.update(p_rms_bar=float(np.sqrt(np.mean(up**2))) / BAR,
                   dp_rms_bar=float(np.sqrt(np.mean((up - u_nom[pres]) ** 2))) / BAR)
    else:
        out.update(p_rms_bar=nan, dp_rms_bar=nan)
    if u_limits is not None:
        lo, hi = (np.asarray(a, dtype=float) for a in u_limits)
        sat = np.any((U < lo - 1e-9) | (U > hi + 1e-9), axis=1)
        out["saturated_s"] = _trapz(sat.astype(float), t)
    else:
        out["saturated_s"] = 0.0
    alpha = [i for i, n in enumerate(res.state_names) if n.split("_")[0] == "alpha"]
    X = res.x[k][:, alpha]
    out["alpha_amp"] = float(0.5 * np.ptp(X, axis=0).max()) if alpha else nan
    return out
