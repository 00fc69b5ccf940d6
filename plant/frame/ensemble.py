"""Seed ensembles of the braking run: a robust onset statistic (thesis 5.3, Fig. 5.5).

The four-magnet model and the activation load are exactly left/right symmetric, so the
asymmetric vibration of a braking run grows from whatever asymmetric seed the run gets
(:mod:`plant.frame.manoeuvre`): its onset speed is a growth time from that seed, not a
stability boundary. A single run therefore says little; this module runs an ensemble
of seeds — lateral offsets of the resting frame (``y_rest_m``, sign and magnitude) plus a
small displacement along the braking-state asym2 shape (``nudge_m``) — and reports each
measure as median and range over the members.

Default ensemble (:func:`seed_members`): magnitudes log-uniform in ``y_range_m``
(0.1 µm – 1 mm: round-off-sized imperfections up to a brake dropped off-centre inside
its stop clearance), random sign, nudge log-uniform in ``nudge_range_m``, drawn from
``numpy.random.default_rng(seed)`` — deterministic for a given seed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from plant.errors import ParameterError
from plant.frame.manoeuvre import (
    BANDS_KMH,
    ENVELOPE_WINDOW_S,
    SETTLE_S,
    ManoeuvreSummary,
    braking_manoeuvre,
    vibration_envelope,
)
from plant.params import BrakeParams
from plant.simulate import SimResult
from plant.symbolic import SymbolicModel
from plant.units import ms_to_kmh

__all__ = [
    "EnsembleResult",
    "SeedMember",
    "band_envelopes",
    "ensemble_stats",
    "onset_ensemble",
    "seed_members",
]

#: Measures summarised over the members (key -> unit).
MEASURES: dict[str, str] = {
    "onset_kmh": "km/h",
    "onset_t": "s",
    "envelope_max_kN": "kN RMS",
    "envelope_max_kmh": "km/h",
    "losses_total": "count (A + C)",
    "losses_15_25": "count (A + C)",
    "losses_lt10": "count (A + C)",
    "env_15_25_kN": "kN RMS (median window)",
    "env_lt10_kN": "kN RMS (median window)",
    "env_ratio_lt10": "− (<10 over 15–25 km/h)",
    "lr_correlation": "−",
}


@dataclass(frozen=True)
class SeedMember:
    """One asymmetric seed of a braking run.

    Attributes
    ----------
    y_rest_m : float
        Lateral offset of the resting frame (m), signed, |y| ≤ 5 mm (stop clearance).
    nudge_m : float
        Amplitude (m, ≥ 0) along the braking-state asym2 shape at the initial speed.
    """

    y_rest_m: float
    nudge_m: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.y_rest_m) and abs(self.y_rest_m) <= 5e-3):
            raise ParameterError(
                f"SeedMember.y_rest_m = {self.y_rest_m!r} m must be finite with |y| <= 5e-3 "
                "(the lateral stop clearance)")
        if not (np.isfinite(self.nudge_m) and 0.0 <= self.nudge_m <= 1e-3):
            raise ParameterError(f"SeedMember.nudge_m = {self.nudge_m!r} m must be in [0, 1e-3]")


def seed_members(n: int = 8, seed: int = 0, y_range_m: tuple[float, float] = (1e-7, 1e-3),
                 nudge_range_m: tuple[float, float] = (1e-8, 1e-6)) -> list[SeedMember]:
    """Deterministic random ensemble of seeds (see the module docstring).

    Parameters
    ----------
    n : int
        Number of members, [1, 1000].
    seed : int
        Seed of ``numpy.random.default_rng``.
    y_range_m, nudge_range_m : (float, float)
        Ranges (m) of the log-uniform magnitudes of the offset and the asym2 nudge
        (``nudge_range_m = (0, 0)`` for no nudge).
    """
    if not (isinstance(n, int) and 1 <= n <= 1000):
        raise ParameterError(f"n = {n!r} must be an integer in [1, 1000]")
    lo, hi = y_range_m
    if not (0 < lo <= hi <= 5e-3):
        raise ParameterError(f"y_range_m = {y_range_m!r} must satisfy 0 < lo <= hi <= 5e-3 m")
    rng = np.random.default_rng(seed)
    mags = 10.0 ** rng.uniform(np.log10(lo), np.log10(hi), n)
    signs = rng.choice([-1.0, 1.0], n)
    nlo, nhi = nudge_range_m
    if nlo == nhi == 0.0:
        nudges = np.zeros(n)
    else:
        if not (0 < nlo <= nhi <= 1e-3):
            raise ParameterError(
                f"nudge_range_m = {nudge_range_m!r} must be (0, 0) or 0 < lo <= hi <= 1e-3 m")
        nudges = 10.0 ** rng.uniform(np.log10(nlo), np.log10(nhi), n)
    return [SeedMember(float(s * m), float(u)) for s, m, u in zip(signs, mags, nudges)]


def band_envelopes(res: SimResult, t_on: float, t_off: float | None) -> dict[str, float]:
    """Median F_B envelope (N RMS, larger of the two stops) per speed band of a run.

    Windows inside ``[t_on + settle, t_off]`` whose speed lies inside a band of
    :data:`~plant.frame.manoeuvre.BANDS_KMH`; NaN for an empty band.
    """
    t = res.t
    v_kmh = ms_to_kmh(np.clip(np.asarray(res["v"], float), 0.0, None))
    ws, ea = vibration_envelope(t, res["F_B_A"])
    _, ec = vibration_envelope(t, res["F_B_C"])
    env = np.fmax(ea, ec)
    mid = np.interp(ws + 0.5 * ENVELOPE_WINDOW_S, t, v_kmh)
    hi_t = np.inf if t_off is None else t_off
    ok = (ws >= t_on + SETTLE_S) & (ws + ENVELOPE_WINDOW_S <= hi_t) & np.isfinite(env)
    out = {}
    for k, (lo, hi) in BANDS_KMH.items():
        m = ok & (mid >= lo) & (mid <= hi)
        out[k] = float(np.median(env[m])) if np.any(m) else float("nan")
    return out


def _member_row(member: SeedMember, s: ManoeuvreSummary, bands: dict[str, float],
                res: SimResult, cpu_s: float) -> dict:
    v_at = float(np.interp(s.envelope_max_t + 0.5 * ENVELOPE_WINDOW_S, res.t,
                           ms_to_kmh(np.asarray(res["v"], float)))) \
        if np.isfinite(s.envelope_max_t) else float("nan")
    lb = s.losses_by_band
    e15, e10 = bands.get("15-25", np.nan), bands.get("<10", np.nan)
    return {
        "y_rest_m": member.y_rest_m, "nudge_m": member.nudge_m,
        "onset_kmh": s.onset_kmh, "onset_t": s.onset_t,
        "envelope_max_kN": s.envelope_max_N / 1e3, "envelope_max_kmh": v_at,
        "losses_total": float(sum(s.stop_contact_losses.values())),
        "losses_15_25": float(sum(lb.get("15-25", {}).values())),
        "losses_lt10": float(sum(lb.get("<10", {}).values())),
        "env_15_25_kN": e15 / 1e3, "env_lt10_kN": e10 / 1e3,
        "env_ratio_lt10": e10 / e15 if e15 > 0 else float("nan"),
        "lr_correlation": s.lr_correlation, "cpu_s": cpu_s,
    }


def ensemble_stats(rows: Sequence[dict]) -> dict[str, dict[str, float]]:
    """Median, min, max and count of finite values of each measure over the members.

    An onset that never happens is NaN for that member and left out of its statistic;
    ``n`` says how many members had a finite value.
    """
    out: dict[str, dict[str, float]] = {}
    for key in MEASURES:
        vals = np.array([r[key] for r in rows], float)
        fin = vals[np.isfinite(vals)]
        if fin.size:
            out[key] = {"median": float(np.median(fin)), "min": float(fin.min()),
                        "max": float(fin.max()), "n": int(fin.size)}
        else:
            out[key] = {"median": float("nan"), "min": float("nan"), "max": float("nan"),
                        "n": 0}
    return out


@dataclass
class EnsembleResult:
    """Members and statistics of a seed ensemble.

    Attributes
    ----------
    members : list of dict
        One row per finished member: the seed, every measure of :data:`MEASURES`, CPU s.
    stats : dict
        :func:`ensemble_stats` of the members.
    n_requested : int
        Members asked for; fewer finished if the CPU budget ran out.
    cpu_s : float
        CPU time of the whole ensemble (s).
    """

    members: list[dict] = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    n_requested: int = 0
    cpu_s: float = 0.0

    def as_dict(self) -> dict:
        """JSON-ready dict (NaN stays NaN: use the project's JSON encoder)."""
        return {"members": self.members, "stats": self.stats, "units": dict(MEASURES),
                "n_requested": self.n_requested, "n_done": len(self.members),
                "cpu_s": self.cpu_s}


def onset_ensemble(
    model: SymbolicModel,
    params: BrakeParams,
    members: Sequence[SeedMember] | None = None,
    *,
    cpu_budget_s: float = np.inf,
    progress: Callable[[int, int], None] | None = None,
    on_member: Callable[[EnsembleResult], None] | None = None,
    **run_kwargs,
) -> EnsembleResult:
    """Braking runs (thesis activation protocol) for every seed, with statistics.

    Parameters
    ----------
    model : SymbolicModel
        A ``four-magnet`` model.
    params : BrakeParams
        Parameters (brake-on values of ``u_src``, ``F_cyl``).
    members : sequence of SeedMember, optional
        Seeds; default :func:`seed_members` ``(8, 0)``.
    cpu_budget_s : float
        Start no further member once this much CPU time (s) is spent; the result then
        holds fewer members than requested (``n_requested`` says how many were asked).
    progress : callable, optional
        Called as ``progress(done, total)`` after each member.
    on_member : callable, optional
        Called with the partial result (statistics of the members so far) after each
        member, e.g. to save it, so a time-boxed run keeps what it finished.
    **run_kwargs
        Passed to :func:`~plant.frame.manoeuvre.braking_manoeuvre` (``t_on``, ``t_off``,
        ``rtol`` …); ``start`` is always ``"activation"``.
    """
    mem = list(seed_members() if members is None else members)
    if not mem:
        raise ParameterError("onset_ensemble needs at least one member")
    if "start" in run_kwargs or "y_rest_m" in run_kwargs or "nudge_m" in run_kwargs:
        raise ParameterError("onset_ensemble sets start, y_rest_m and nudge_m itself")
    t_on = float(run_kwargs.get("t_on", 0.5))
    t_off = run_kwargs.get("t_off", 7.0)
    out = EnsembleResult(n_requested=len(mem))
    c0 = time.process_time()
    for k, m in enumerate(mem):
        if time.process_time() - c0 >= cpu_budget_s:
            break
        c1 = time.process_time()
        res, s = braking_manoeuvre(model, params, start="activation", y_rest_m=m.y_rest_m,
                                   nudge_m=m.nudge_m, **run_kwargs)
        out.members.append(_member_row(m, s, band_envelopes(res, t_on, t_off), res,
                                       time.process_time() - c1))
        if progress is not None:
            progress(k + 1, len(mem))
        if on_member is not None:
            out.stats = ensemble_stats(out.members)
            out.cpu_s = time.process_time() - c0
            on_member(out)
    out.stats = ensemble_stats(out.members)
    out.cpu_s = time.process_time() - c0
    return out
