"""The one metric set of the suite (docs/model_notes.md), on any simulation result.

One function, :func:`run_metrics`, evaluates a :class:`~plant.simulate.SimResult` over a
time window; the braking manoeuvres (:func:`plant.scenarios.run_braking`, ``mtbctl
brake``, the study analysis ``braking``), the active-control harness
(controllers/evaluation.py) and the reports all use it, with its building blocks
:func:`vibration` and :func:`equivalent_brake_force`. The gymnasium environments report
the same quantities per episode (docs/envs.md, "Contract report").

Definitions (SI, keys of the returned dict):

- ``F_B_vib_rms``, ``F_B_vib_pp`` (N): RMS and peak-to-peak of the vibration part of the
  stop force (F_B minus its centred 0.2 s moving average, 5 periods at 25 Hz); on models
  with several magnets the largest over the per-magnet stop forces ``F_B_<m>`` (the
  thesis measures F_B,A,x and F_B,C,x separately; in an asymmetric mode the total
  cancels);
- ``F_B_eq`` (N): equivalent brake force (1.17)-(1.19), int F_B v dt / int v dt (the
  mean brake force at constant speed);
- ``F_B_mean`` (N): plain time mean;
- ``F_B_demand`` (N), ``F_B_eq_ratio`` (-): the braking-force contract. The brake
  control unit demands a mean brake force (given as ``F_B_demand``, a number or one
  value per sample, e.g. the vibration-free steady brake force along the run);
  ``F_B_demand`` is its equivalent value (weighted by v like F_B_eq) and
  ``F_B_eq_ratio`` = F_B_eq / F_B_demand. A controller that lowers the vibration by
  raising the mean force shows a ratio above 1 (compare controllers at equal F_B_eq,
  within 2 %); NaN when no demand is given;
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
  ``du_rms`` (V): RMS of its deviation from ``u_nominal``; ``du_mean`` (V): mean of that
  deviation (a raised mean voltage shows here);
- ``p_rms_bar``, ``dp_rms_bar``, ``dp_mean_bar`` (bar): the same for the pressure
  command(s), if any (over all cylinders);
- ``saturated_s`` (s): time during which any command lies outside its limits;
- ``alpha_amp`` (rad): half the peak-to-peak of the frame deflection(s), largest magnet;
  ``alpha_max_abs`` (rad): largest |alpha| of any magnet;
- ``source_energy_J`` (J): energy delivered by the source(s), ∫ P_el_src dt (NaN when
  the model has no power outputs).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from plant.simulate import SimResult
from plant.units import BAR

__all__ = ["DEFAULT_VEHICLE_MASS", "METRIC_KEYS", "METRIC_UNITS", "equivalent_brake_force",
           "run_metrics", "vibration"]

DEFAULT_VEHICLE_MASS = 1800.0
"""Vehicle mass braked per magnet (kg) for ``stopping_distance_m``."""

METRIC_KEYS: tuple[str, ...] = (
    "F_B_vib_rms", "F_B_vib_pp", "F_B_eq", "F_B_mean", "F_B_demand", "F_B_eq_ratio",
    "stop_contact_lost_s", "stopping_distance_m", "u_rms", "du_rms", "du_mean", "u_min",
    "u_max", "p_rms_bar", "dp_rms_bar", "dp_mean_bar", "saturated_s", "alpha_amp",
    "alpha_max_abs", "source_energy_J",
)
"""Keys of :func:`run_metrics`, in table order."""

METRIC_UNITS: dict[str, str] = {
    "F_B_vib_rms": "N", "F_B_vib_pp": "N", "F_B_eq": "N", "F_B_mean": "N",
    "F_B_demand": "N", "F_B_eq_ratio": "-", "stop_contact_lost_s": "s",
    "stopping_distance_m": "m", "u_rms": "V", "du_rms": "V", "du_mean": "V", "u_min": "V",
    "u_max": "V", "p_rms_bar": "bar", "dp_rms_bar": "bar", "dp_mean_bar": "bar",
    "saturated_s": "s", "alpha_amp": "rad", "alpha_max_abs": "rad", "source_energy_J": "J",
}
"""Unit of every metric of :data:`METRIC_KEYS` (as the module docstring defines them)."""


def vibration(t: np.ndarray, signal: np.ndarray, window_s: float = 0.2) -> np.ndarray:
    """``signal`` minus its centred moving average over ``window_s`` (s): the vibration
    part (5 periods at 25 Hz with the default)."""
    dt = float(np.median(np.diff(t)))
    n = max(1, round(window_s / dt))
    kern = np.ones(n) / n
    pad = np.pad(signal, (n // 2, n - 1 - n // 2), mode="edge")
    return signal - np.convolve(pad, kern, mode="valid")


def equivalent_brake_force(res: SimResult, t_on: float, t_off: float | None = None,
                           signal: str = "F_B") -> float:
    """Equivalent brake force (1.17)-(1.19): W = int F_B v dt / int v dt over the time of
    brake application [t_on, t_off] (N); NaN without a scheduled speed."""
    t_off = res.t[-1] if t_off is None else t_off
    k = (res.t >= t_on) & (res.t <= t_off)
    v = res.params["v"][k] if "v" in res.params else np.full(k.sum(), np.nan)
    dist = np.trapezoid(v, res.t[k])
    if not dist > 0:
        return float("nan")
    return float(np.trapezoid(res[signal][k] * v, res.t[k]) / dist)


def _trapz(y: np.ndarray, t: np.ndarray) -> float:
    return float(np.trapezoid(y, t)) if t.size > 1 else 0.0


def run_metrics(
    res: SimResult,
    t_start: float = 0.0,
    t_end: float | None = None,
    *,
    v: float | np.ndarray | None = None,
    u_nominal: ArrayLike | None = None,
    u_limits: tuple[Sequence[float], Sequence[float]] | None = None,
    n_magnets: int = 1,
    m_vcl: float = DEFAULT_VEHICLE_MASS,
    contact_threshold: float | Sequence[float] = 0.0,
    F_B_demand: float | np.ndarray | None = None,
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
    F_B_demand : float or array, optional
        Demanded mean brake force (N), constant or one value per sample of ``res``
        (the braking-force contract, see the module docstring).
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
    nan = float("nan")
    if F_B_demand is not None:
        dem_all = np.broadcast_to(np.asarray(F_B_demand, dtype=float), res.t.shape)
        dem = dem_all[k]
        F_dem = _trapz(dem * vv, t) / dist if dist > 0 else float(np.mean(dem))
    else:
        F_dem = nan
    out = {
        "F_B_vib_rms": float(np.sqrt(np.mean(vib**2))),
        "F_B_vib_pp": float(np.ptp(vib)),
        "F_B_eq": float(F_eq),
        "F_B_mean": float(np.mean(fb)),
        "F_B_demand": float(F_dem),
        "F_B_eq_ratio": float(F_eq / F_dem) if F_dem == F_dem and F_dem != 0 else nan,
        "stop_contact_lost_s": lost,
        "stopping_distance_m": float(stop),
    }
    names = res.input_names
    U = res.u[k]
    u_nom = np.asarray(U[0] if u_nominal is None else u_nominal, dtype=float)
    volt = [i for i, n in enumerate(names)
            if n in ("u_cmd", "u_src") or n.startswith(("u_cmd_", "u_src_"))]
    pres = [i for i, n in enumerate(names) if n.startswith("p_cmd")]
    if volt:  # one converter, or one per loop: over all voltage commands
        uv = U[:, volt]
        du = uv - u_nom[volt][None, :]
        out.update(u_rms=float(np.sqrt(np.mean(uv**2))),
                   du_rms=float(np.sqrt(np.mean(du**2))), du_mean=float(np.mean(du)),
                   u_min=float(uv.min()), u_max=float(uv.max()))
    else:
        out.update(u_rms=nan, du_rms=nan, du_mean=nan, u_min=nan, u_max=nan)
    if pres:
        up = U[:, pres]
        dp = up - u_nom[pres][None, :]
        out.update(p_rms_bar=float(np.sqrt(np.mean(up**2))) / BAR,
                   dp_rms_bar=float(np.sqrt(np.mean(dp**2))) / BAR,
                   dp_mean_bar=float(np.mean(dp)) / BAR)
    else:
        out.update(p_rms_bar=nan, dp_rms_bar=nan, dp_mean_bar=nan)
    if u_limits is not None:
        lo, hi = (np.asarray(a, dtype=float) for a in u_limits)
        sat = np.any((U < lo - 1e-9) | (U > hi + 1e-9), axis=1)
        out["saturated_s"] = _trapz(sat.astype(float), t)
    else:
        out["saturated_s"] = 0.0
    alpha = [i for i, n in enumerate(res.state_names) if n.split("_")[0] == "alpha"]
    X = res.x[k][:, alpha]
    out["alpha_amp"] = float(0.5 * np.ptp(X, axis=0).max()) if alpha else nan
    out["alpha_max_abs"] = float(np.abs(X).max()) if alpha else nan
    out["source_energy_J"] = (_trapz(res["P_el_src"][k], t)
                              if "P_el_src" in res.output_names else nan)
    return out
