"""Braking manoeuvres of the four-magnet frame model (thesis 5.3, Figs. 5.5/5.6, 6.10).

Two ways to start a run (``start``):

- ``"activation"`` (the thesis' protocol, 5.3 and 6.2.3): the brake is off at t = 0, its
  magnets resting on the rail (weight only, no flux, cylinders unpressurised) at the
  initial speed. At ``t_on`` (thesis 0.5 s) the source voltage ``u_src`` and the cylinder
  force ``F_cyl`` are switched on, each as a linear ramp over ``t_ramp`` (default 5 ms,
  short against the electrical time constant, ≈ 0.1 s; it only keeps the contact impact
  of the cylinder force integrable), and switched off the same way at ``t_off`` (thesis
  7 s, ≈ 3 km/h). The speed falls linearly from t = 0 to standstill at ``t_stop``
  (thesis 43.2 km/h → 0 in 7.5 s, so 20 km/h at 4 s and 3 km/h at 7 s).
- ``"steady"``: start in the braking steady state at the initial speed, brake on from
  t = 0 (the activation transient is skipped).

The model is left/right symmetric and the activation is a left/right-symmetric load, so
on its own it excites only the symmetric modes; the asymmetric ones (asym2 among them)
start from round-off unless seeded. Two seeds are offered: ``y_rest_m``, a lateral
rigid-body offset of the resting frame (the brake drops somewhere inside the lateral stop
clearance; in each side's own sign convention a lateral shift has the pattern
(+,+,−,−) of asym2), and ``nudge_m``, a displacement along the braking-state asym2 mode
shape at t = 0. μ follows μ(v) of the model's friction law through the scheduled ``v``.
Integrated by :mod:`plant.simulate`: by default the compiled trapezoidal rule of
:mod:`plant.fixed_step` (substep ``h`` = 0.1 ms), chosen by measurement against a
tight-tolerance CVODES reference (docs/frame.md, "Speed"); ``method="cvodes"`` selects
CVODES BDF with the exact AD Jacobian.

:func:`summarise` measures the run: the vibration envelope of the brake force (RMS of
F_B − its linear trend in 0.25 s windows), the onset (first window above a threshold),
peak-to-peak per speed band, stop-contact losses per band and the left/right correlation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plant.errors import ParameterError, unknown_choice
from plant.frame.linear_modes import frame_modes, system_matrix
from plant.frame.steady import frame_steady_state
from plant.model_info import frame_info
from plant.operating_point import OperatingPoint
from plant.params import BrakeParams
from plant.schedules import Schedule, ramp_to_zero
from plant.simulate import SimResult, Simulator
from plant.symbolic import SymbolicModel
from plant.units import kmh_to_ms, ms_to_kmh

__all__ = [
    "BANDS_KMH",
    "ENVELOPE_WINDOW_S",
    "ONSET_RMS_N",
    "SETTLE_S",
    "STARTS",
    "Y_REST_DEFAULT",
    "ManoeuvreSummary",
    "activation_schedules",
    "braking_manoeuvre",
    "lateral_shift",
    "rest_state",
    "summarise",
    "vibration_envelope",
]

#: Ways to start a braking run.
STARTS: tuple[str, ...] = ("activation", "steady")
#: Speed bands (km/h) of the summary: name -> (lower, upper) edge.
BANDS_KMH: dict[str, tuple[float, float]] = {">30": (30.0, np.inf), "15-25": (15.0, 25.0),
                                             "<10": (0.5, 10.0)}
#: Window (s) of the brake-force vibration envelope (7 periods of the 28 Hz mode).
ENVELOPE_WINDOW_S = 0.25
#: Envelope threshold (N RMS of the oscillating part of F_B at one stop) that marks the
#: onset of vibrations: 0.5 kN RMS ≈ 1.4 kN peak-to-peak ≈ 4 % of the ≈ 12–16 kN a stop
#: carries; the run-to-run μ(v) trend inside a window is removed first, so Design 2 stays
#: below 0.05 kN.
ONSET_RMS_N = 500.0
#: Time after activation (s) excluded from the onset search and the band amplitudes:
#: the flux and the brake force build up in ≈ 0.3–0.5 s (electrical time constant and
#: the contact settling).
SETTLE_S = 0.5
#: Default lateral offset (m) of the resting frame for ``start="activation"``.
Y_REST_DEFAULT = 1e-3


@dataclass(frozen=True)
class ManoeuvreSummary:
    """Key numbers of a braking run.

    Attributes
    ----------
    stop_contact_losses : dict of str to int
        Number of times F_B at stop A / C dropped below 1 % of its braking steady value
        while the vehicle moves (v > 1 km/h) and the brake is on.
    fb_pp_kN : dict of str to float
        Peak-to-peak F_B_A (kN) in the speed bands ``>30``, ``15-25``, ``<10`` km/h
        (brake on, after the activation transient).
    lr_correlation : float
        Correlation of the F_B_A and F_B_C fluctuations in the 15–25 km/h band
        (−1 = asymmetric, left against right).
    wall_s : float
        Wall-clock time of the integration (s).
    losses_by_band : dict of str to dict of str to int
        Stop-contact losses per speed band and stop (``{">30": {"A": n, "C": n}, …}``).
    onset_t : float
        First time (s, start of the envelope window) the F_B vibration envelope at
        either stop exceeds ``onset_threshold_N`` after the activation transient, while
        the brake is on and the vehicle moves (v > 1 km/h at the window's end); NaN if
        never.
    onset_kmh : float
        Speed at ``onset_t`` (km/h), NaN if never.
    onset_threshold_N : float
        Envelope threshold used (N RMS).
    envelope_max_N : float
        Largest envelope value after the activation transient (N RMS, either stop).
    envelope_max_t : float
        Window start of that maximum (s).
    inward_open_t : dict of str to float
        First time (s) after the activation transient each inward endpiece contact
        (A2, B2, C2, D2) is open (status < 0.5); NaN if it stays closed, the window start
        if it is open from there on (thesis 5.3: the inner endpieces lose contact as the
        vibrations begin).
    stop_loss_t : float
        Time (s) of the first stop-contact loss counted in ``stop_contact_losses``
        (either stop), NaN if none.
    """

    stop_contact_losses: dict[str, int]
    fb_pp_kN: dict[str, float]
    lr_correlation: float
    wall_s: float
    losses_by_band: dict[str, dict[str, int]] = field(default_factory=dict)
    onset_t: float = float("nan")
    onset_kmh: float = float("nan")
    onset_threshold_N: float = ONSET_RMS_N
    envelope_max_N: float = float("nan")
    envelope_max_t: float = float("nan")
    inward_open_t: dict[str, float] = field(default_factory=dict)
    stop_loss_t: float = float("nan")

    def as_dict(self) -> dict:
        """JSON-ready dict (stable keys: the attribute names)."""
        return {
            "stop_contact_losses": dict(self.stop_contact_losses),
            "fb_pp_kN": dict(self.fb_pp_kN), "lr_correlation": self.lr_correlation,
            "wall_s": self.wall_s,
            "losses_by_band": {k: dict(v) for k, v in self.losses_by_band.items()},
            "onset_t": self.onset_t, "onset_kmh": self.onset_kmh,
            "onset_threshold_N": self.onset_threshold_N,
            "envelope_max_N": self.envelope_max_N, "envelope_max_t": self.envelope_max_t,
            "inward_open_t": dict(self.inward_open_t), "stop_loss_t": self.stop_loss_t,
        }


def activation_schedules(u_on: float, f_cyl: float, t_on: float, t_off: float | None,
                         t_ramp: float = 5e-3) -> tuple[Schedule, Schedule]:
    """Schedules of ``u_src`` (V) and ``F_cyl`` (N): off, linear ramp up over ``t_ramp``
    from ``t_on``, on, linear ramp down from ``t_off`` (s; None: stays on)."""
    if not (t_on >= 0 and t_ramp > 0):
        raise ParameterError(f"activation needs t_on >= 0 and t_ramp > 0 (got t_on={t_on}, "
                             f"t_ramp={t_ramp})")
    if t_off is not None and t_off < t_on + t_ramp:
        raise ParameterError(f"brake deactivation t_off = {t_off} s must come after the "
                             f"activation ramp (t_on + t_ramp = {t_on + t_ramp} s)")
    times = [t_on, t_on + t_ramp]
    shape = [0.0, 1.0]
    if t_off is not None:
        times += [t_off, t_off + t_ramp]
        shape += [1.0, 0.0]
    if t_on > 0:
        times, shape = [0.0, *times], [0.0, *shape]
    return (Schedule(tuple(times), tuple(u_on * s for s in shape), kind="linear"),
            Schedule(tuple(times), tuple(f_cyl * s for s in shape), kind="linear"))


def lateral_shift(model: SymbolicModel, d: float) -> np.ndarray:
    """Reduced coordinates ``q`` of a lateral rigid-body shift of the frame by ``d`` (m,
    global +y) — exact, the rigid-body motions are in the reduction basis."""
    T = frame_info(model).maps
    rows = np.vstack([T[n] for n in T])  # (3 n_points) x n_q
    target = np.tile([0.0, d, 0.0], len(T))
    q, *_ = np.linalg.lstsq(rows, target, rcond=None)
    return q


def rest_state(model: SymbolicModel, params: BrakeParams, y_rest_m: float = 0.0,
               x_guess: np.ndarray | None = None) -> OperatingPoint:
    """The brake off and resting on the rail at ``params.v``: weight only (F_cyl = 0),
    no flux, frame centred (then shifted laterally by ``y_rest_m``).

    With no flux nothing centres the frame laterally inside the stop clearance (the rest
    state is neutral in y); the centred one is taken as the limit u_src → 0 of the
    magnetised state (solved at 1e-3 u_src, where the magnetic forces are 1e-6 of the
    nominal ones, then the fluxes are set to zero).
    """
    p_off = params.replace(F_cyl=0.0)
    u_eps = 1e-3 * (params.u_src if params.u_src > 0 else 1.0)
    op = frame_steady_state(model, p_off, x_guess, u=u_eps)
    x = op.x.copy()
    nq = frame_info(model).n_q
    x[2 * nq: 2 * nq + 8] = 0.0
    # the centring at u_eps is weak (1e-6 of nominal): Newton's residual tolerance leaves
    # a rigid lateral offset of ~0.1 µm, an unintended asymmetric seed; remove it (the
    # symmetric deformation has y_A = -y_C, y_B = -y_D in global y)
    T = frame_info(model).maps
    ends = [f"{j}{k}" for j in "ABCD" for k in "12"]
    d_err = float(np.mean([T[c][1] @ x[:nq] for c in ends]))
    x[:nq] += lateral_shift(model, y_rest_m - d_err)
    u0 = np.zeros(1)
    return OperatingPoint(
        model_name=model.name, x=x, u=u0, p=op.p, params=p_off,
        state_names=model.state_names, outputs=model.output_values(x, u0, op.p),
        residual=float(np.abs(np.asarray(model.f(x, u0, op.p)).ravel()).max()),
        iterations=op.iterations,
    )


def _asym2_direction(model: SymbolicModel, op: OperatingPoint) -> np.ndarray | None:
    """Real mode shape of asym2 at ``op`` (positions and rates), scaled to 1 m at A1."""
    A = system_matrix(model, op)
    lam, V = np.linalg.eig(A)
    labelled = {m.label: m for m in frame_modes(model, op, A=A)}
    target = labelled.get("asym2")
    if target is None:
        return None
    k = int(np.argmin(np.abs(lam - complex(target.re, target.im))))
    vec = V[:, k]
    info = frame_info(model)
    nq = info.n_q
    yA1 = info.maps["A1"][1] @ vec[:nq]
    vec = (vec * np.conj(yA1) / abs(yA1)).real
    return vec[: 2 * nq] / abs(info.maps["A1"][1] @ vec[:nq])


def braking_manoeuvre(
    model: SymbolicModel,
    params: BrakeParams,
    v0_kmh: float = 43.2,
    t_stop: float = 7.5,
    t_end: float = 8.0,
    nudge_m: float | None = None,
    rtol: float = 1e-6,
    atol: float = 1e-9,
    dt_out: float = 1e-3,
    *,
    start: str = "steady",
    t_on: float = 0.5,
    t_off: float | None = 7.0,
    t_ramp: float = 5e-3,
    y_rest_m: float | None = None,
    onset_threshold_N: float = ONSET_RMS_N,
    method: str = "trapezoidal",
    h: float = 1e-4,
) -> tuple[SimResult, ManoeuvreSummary]:
    """Simulate a braking run with prescribed speed ramp v0 → 0 at ``t_stop``.

    Parameters
    ----------
    model : SymbolicModel
        A ``four-magnet`` model (prescribed speed, no vehicle DoF).
    params : BrakeParams
        Parameters (``v`` is scheduled; ``u_src`` and ``F_cyl`` are the brake-on values).
    v0_kmh : float
        Initial speed (km/h). Thesis: 43.2.
    t_stop, t_end : float
        Standstill time and end of the run (s). Thesis: 7.5 and 7.5 (Fig. 5.5) / 8
        (Fig. 6.10).
    nudge_m : float, optional
        Initial lateral amplitude at A1 along the braking-state asym2 mode shape at v0
        (m). Default 1e-4 for ``start="steady"``, 0 for ``"activation"``.
    rtol, atol : float
        Tolerances: of CVODES (``method="cvodes"``) or of the Newton iteration of each
        trapezoidal substep.
    dt_out : float
        Output interval (s).
    start : {"steady", "activation"}
        Start in the braking steady state, or with the brake off and the thesis'
        activation protocol (module docstring).
    t_on, t_off : float
        Activation and deactivation times (s) of ``"activation"`` (thesis 0.5 / 7);
        ``t_off=None`` keeps the brake on.
    t_ramp : float
        Duration of the linear voltage and cylinder-force ramps (s).
    y_rest_m : float, optional
        Lateral rigid-body offset of the resting frame (m, ``"activation"`` only; default
        :data:`Y_REST_DEFAULT` = 1 mm, a brake dropped off-centre inside its ±5 mm stop
        clearance; 0 = exactly centred: the asymmetric modes then start from round-off
        only, see plant/frame/NOTES.md for the onset against the offset).
    onset_threshold_N : float
        Envelope threshold of the onset (N RMS).
    method : str
        Integrator (:class:`plant.simulate.Simulator`): ``"trapezoidal"`` (default;
        fixed substep ``h``, compiled; onset, envelope and stop-contact statistics
        against tight CVODES in docs/frame.md "Speed") or ``"cvodes"`` (adaptive BDF,
        ``rtol``/``atol``, about 20× slower).
    h : float
        Substep of the fixed-step methods (s).

    Returns
    -------
    (SimResult, ManoeuvreSummary)
        ``res.info`` gains ``start``, ``t_on``, ``t_off``, ``nudge_m``, ``y_rest_m``.
    """
    if start not in STARTS:
        raise unknown_choice("start", start, STARTS, error=ParameterError)
    if not (t_end > 0 and t_stop > 0 and v0_kmh > 0):
        raise ParameterError(f"need v0_kmh > 0, t_stop > 0 and t_end > 0 (got {v0_kmh}, "
                             f"{t_stop}, {t_end})")
    if start == "steady" and y_rest_m:
        raise ParameterError("y_rest_m applies to start='activation' only")
    if y_rest_m is None:
        y_rest_m = Y_REST_DEFAULT if start == "activation" else 0.0
    if nudge_m is None:
        nudge_m = 1e-4 if start == "steady" else 0.0
    v0 = kmh_to_ms(v0_kmh)
    op = frame_steady_state(model, params.replace(v=v0))
    schedules = {"v": ramp_to_zero(v0, v0 / t_stop)}
    inputs = {}
    if start == "steady":
        x0 = op.x.copy()
        on_window = (0.0, np.inf)
    else:
        x0 = rest_state(model, params.replace(v=v0), y_rest_m).x
        u_s, f_s = activation_schedules(params.u_src, params.F_cyl, t_on, t_off, t_ramp)
        for nm in model.input_names:  # u_src, or every u_src_<loop> (loop_sources)
            if nm == "u_src" or nm.startswith("u_src_"):
                inputs[nm] = u_s
        schedules["F_cyl"] = f_s
        on_window = (t_on + SETTLE_S, np.inf if t_off is None else t_off)
    if nudge_m > 0:
        vec = _asym2_direction(model, op)
        if vec is not None:
            x0[: vec.size] += nudge_m * vec
    sim = Simulator(model, params, inputs=inputs, param_schedules=schedules,
                    rtol=rtol, atol=atol, method=method, h=h)
    res = sim.run(t_end, x0, dt_out=dt_out)
    res.info.update(start=start, t_on=t_on if start == "activation" else 0.0,
                    t_off=t_off if start == "activation" else None, nudge_m=nudge_m,
                    y_rest_m=y_rest_m)
    return res, summarise(res, op.outputs, on_window=on_window,
                          onset_threshold_N=onset_threshold_N)


def vibration_envelope(t: np.ndarray, f: np.ndarray, window: float = ENVELOPE_WINDOW_S
                       ) -> tuple[np.ndarray, np.ndarray]:
    """RMS of the oscillating part of ``f`` in consecutive windows.

    The oscillating part is ``f`` minus its least-squares straight line inside each
    window (removes the slow μ(v) trend of the brake force).

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        Window start times (s) and RMS values (unit of ``f``).
    """
    t = np.asarray(t, float)
    f = np.asarray(f, float)
    starts = np.arange(t[0], t[-1] - window + 1e-9, window)
    rms = np.full(starts.size, np.nan)
    for k, a in enumerate(starts):
        m = (t >= a) & (t < a + window)
        if np.count_nonzero(m) < 4:
            continue
        tt, ff = t[m], f[m]
        c = np.polyfit(tt - a, ff, 1)
        rms[k] = float(np.sqrt(np.mean((ff - np.polyval(c, tt - a)) ** 2)))
    return starts, rms


def summarise(res: SimResult, steady: dict, *, on_window: tuple[float, float] = (0.0, np.inf),
              onset_threshold_N: float = ONSET_RMS_N) -> ManoeuvreSummary:
    """Onset, band amplitudes, stop-contact losses and left/right phase of a braking run.

    Parameters
    ----------
    res : SimResult
        Run with the scheduled ``v`` and the outputs ``F_B_A``, ``F_B_C``.
    steady : dict
        Outputs of the braking steady state at the initial speed (its ``F_B_A``/``F_B_C``
        set the 1 % threshold of a stop-contact loss).
    on_window : (float, float)
        Time span (s) counted as brake on and settled (losses, bands, onset search).
    onset_threshold_N : float
        Envelope threshold of the onset (N RMS).
    """
    t = res.t
    v_kmh = np.clip(ms_to_kmh(res["v"] if "v" in res.columns else 0 * t), 0, None)
    on = (t >= on_window[0]) & (t <= on_window[1])
    moving = v_kmh > 1.0  # at standstill friction, hence F_B, vanishes anyway
    bands = {k: on & (v_kmh >= lo) & (v_kmh <= hi) if np.isfinite(hi) else on & (v_kmh > lo)
             for k, (lo, hi) in BANDS_KMH.items()}
    fa, fc = res["F_B_A"], res["F_B_C"]
    losses: dict[str, int] = {}
    by_band: dict[str, dict[str, int]] = {k: {} for k in bands}
    loss_t = np.inf
    for s, fb in (("A", fa), ("C", fc)):
        low = fb < 0.01 * steady[f"F_B_{s}"]
        drop = np.r_[False, low[1:] & ~low[:-1]] & moving & on
        losses[s] = int(np.count_nonzero(drop))
        if drop.any():
            loss_t = min(loss_t, float(t[np.argmax(drop)]))
        for k, m in bands.items():
            by_band[k][s] = int(np.count_nonzero(drop & m))
    pp = {k: float(np.ptp(fa[m]) / 1e3) if np.any(m) else float("nan") for k, m in bands.items()}
    m = bands["15-25"]
    if np.count_nonzero(m) > 10:
        da, dc = fa[m] - np.mean(fa[m]), fc[m] - np.mean(fc[m])
        den = np.sqrt(np.sum(da**2) * np.sum(dc**2))
        corr = float(np.sum(da * dc) / den) if den > 0 else float("nan")
    else:
        corr = float("nan")
    ws, ea = vibration_envelope(t, fa)
    _, ec = vibration_envelope(t, fc)
    env = np.fmax(ea, ec)
    ok = (ws >= on_window[0]) & (ws + ENVELOPE_WINDOW_S <= min(on_window[1], t[-1]) + 1e-9)
    # only while moving: at standstill the friction and with it F_B fall away (a step,
    # not a vibration)
    ok &= np.interp(ws + ENVELOPE_WINDOW_S, t, v_kmh) > 1.0
    onset_t = onset_kmh = env_max = env_t = float("nan")
    if np.any(ok & np.isfinite(env)):
        idx = np.flatnonzero(ok)
        above = idx[env[idx] > onset_threshold_N]
        if above.size:
            onset_t = float(ws[above[0]])
            onset_kmh = float(np.interp(onset_t, t, v_kmh))
        k = idx[np.nanargmax(env[idx])]
        env_max, env_t = float(env[k]), float(ws[k])
    inward = {}
    for c in ("A2", "B2", "C2", "D2"):
        if f"closed_{c}" not in res.columns:
            continue
        open_ = (res[f"closed_{c}"] < 0.5) & on
        inward[c] = float(t[np.argmax(open_)]) if np.any(open_) else float("nan")
    return ManoeuvreSummary(losses, pp, corr, float(res.info.get("wall_s", float("nan"))),
                            by_band, onset_t, onset_kmh, onset_threshold_N, env_max, env_t,
                            inward, loss_t if np.isfinite(loss_t) else float("nan"))
