"""Analyses of the ``four-magnet`` frame model (thesis ch. 5–6, docs/model_notes.md).

- :func:`frame_steady_state`: steady state by damped Newton with the exact AD Jacobian
  and a residual-based stop (the frame's modal coordinates are ~1e-5 while contact forces
  are ~1e4 N, so a step-size criterion alone stalls at round-off), with continuation from
  a previous solution (contacts closed, frame at rest is the default start);
- :func:`contacts`: per contact point ``closed`` and ``F_N``;
- :func:`frame_modes`: eigenvalues of the linearisation with mode labels from the mode
  shapes (:func:`plant.frame.modes.label_modes`), ``real`` for real eigenvalues;
- :func:`speed_sweep` (Fig. 5.3), :func:`contact_sweep` (Fig. 5.1, Table 5.2),
  :func:`stability_map` (Fig. 6.5, vectorised Newton + eigenvalues over a grid column
  with ``casadi.Function.map``), :func:`design_forces` (Figs. 6.3/6.4).

Parameters are :class:`~plant.params.BrakeParams`; speeds in m/s (the CLI converts).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from plant.errors import SteadyStateError
from plant.frame.geometry import MAGNETS
from plant.frame.model import CONTACT_POINTS
from plant.frame.modes import label_modes
from plant.operating_point import OperatingPoint
from plant.params import BrakeParams
from plant.symbolic import PARAM_NAMES, SymbolicModel, pack_params

__all__ = [
    "FrameMode",
    "contact_sweep",
    "contacts",
    "design_forces",
    "frame_modes",
    "frame_steady_state",
    "mode_by_label",
    "mode_nudge",
    "speed_sweep",
    "stability_map",
]

#: Absolute residual (2-norm of xdot in SI units) accepted as converged: the round-off
#: floor of the model is about 1e-7 (contact forces ~1e4 N on unit modal masses).
_ATOL = 1e-6

#: Modes above this frequency (Hz) are contact / stiff-element modes, labelled ``other``.
F_MAX_LABEL = 60.0


def _newton(model: SymbolicModel, x, u, p, tol: float, max_iter: int):
    x = np.asarray(x, float).copy()
    fx = np.asarray(model.f(x, u, p)).ravel()
    n0 = np.linalg.norm(fx)
    best = n0
    for k in range(1, max_iter + 1):
        J = np.asarray(model.f_and_dfdx(x, u, p)[1])
        try:
            step = np.linalg.solve(J, fx)
        except np.linalg.LinAlgError:
            return x, k, False, best
        lam = 1.0
        while lam > 1e-6:
            xn = x - lam * step
            fn = np.asarray(model.f(xn, u, p)).ravel()
            nn = np.linalg.norm(fn)
            if np.all(np.isfinite(fn)) and nn <= (1 - 1e-4 * lam) * best:
                break
            lam *= 0.5
        else:
            return x, k, best <= max(tol * n0, _ATOL), best
        x, fx, best = xn, fn, nn
        if best <= max(tol * n0, _ATOL):
            return x, k, True, best
    return x, max_iter, False, best


def _ptc(model: SymbolicModel, x, u, p, max_iter: int = 400):
    """Pseudo-transient continuation: implicit-Euler steps with a growing time step.

    Follows the (damped) dynamics towards an equilibrium and so jumps over folds of the
    steady-state branch (snap-through of a contact), where plain Newton has no nearby
    root. The result is polished by Newton.
    """
    x = np.asarray(x, float).copy()
    n = len(x)
    fx = np.asarray(model.f(x, u, p)).ravel()
    res = np.linalg.norm(fx)
    dt = 1e-4
    for _ in range(max_iter):
        J = np.asarray(model.f_and_dfdx(x, u, p)[1])
        try:
            dx = np.linalg.solve(np.eye(n) / dt - J, fx)
        except np.linalg.LinAlgError:
            return x, False
        xn = x + dx
        fn = np.asarray(model.f(xn, u, p)).ravel()
        rn = np.linalg.norm(fn)
        if not np.all(np.isfinite(fn)) or rn > 1e3 * max(res, 1.0):
            dt *= 0.25
            if dt < 1e-12:
                return x, False
            continue
        dt = min(dt * min(max(res / max(rn, 1e-300), 0.5), 4.0), 1e6)
        x, fx, res = xn, fn, rn
        if res < 1e-3:
            break
    x, _, ok, _ = _newton(model, x, u, p, 1e-12, 50)
    return x, ok


def _continue(model, x, u, p_from, p_to, tol, max_iter):
    """Adaptive continuation x(p_from) -> x(p_to) along the straight parameter path."""
    s_done, ds, its, ok = 0.0, 0.25, 0, False
    while s_done < 1.0 and ds > 1.0 / 512:
        s_new = min(1.0, s_done + ds)
        xt, k, ok, _ = _newton(model, x, u, (1 - s_new) * p_from + s_new * p_to, tol, max_iter)
        its += k
        if ok:
            x, s_done, ds = xt, s_new, min(0.5, 2 * ds)
        else:
            ds *= 0.5
    return x, s_done >= 1.0, its


def _input_vector(model: SymbolicModel, params: BrakeParams, u) -> np.ndarray:
    """Full input vector from None (nominal), a scalar u_src or a vector.

    A scalar (or None: ``params.u_src``) sets ``u_src``, or every per-loop source
    ``u_src_<loop>`` of a model built with ``loop_sources=True``.
    """
    n = model.n_inputs
    if u is None or np.ndim(u) == 0:
        vec = np.zeros(n)
        idx = [k for k, nm in enumerate(model.input_names)
               if nm == "u_src" or nm.startswith("u_src_")] or [0]
        vec[idx] = float(params.u_src if u is None else u)
        return vec
    vec = np.asarray(u, dtype=float).ravel()
    if vec.size == 1 and n > 1:
        return _input_vector(model, params, float(vec[0]))
    if vec.size != n:
        raise SteadyStateError(
            f"frame steady state: u has {vec.size} entries, model {model.name!r} has "
            f"{n} inputs ({', '.join(model.input_names)})")
    return vec


def frame_steady_state(
    model: SymbolicModel,
    params: BrakeParams,
    x0: np.ndarray | None = None,
    *,
    u: float | Sequence[float] | np.ndarray | None = None,
    tol: float = 1e-12,
    max_iter: int = 50,
    path: Sequence[BrakeParams] = (),
) -> OperatingPoint:
    """Steady state of the frame model, with optional continuation.

    Parameters
    ----------
    model : SymbolicModel
        A ``four-magnet`` model.
    params : BrakeParams
        Parameters of the wanted steady state.
    x0 : array, optional
        Start (default: the model's guess, frame at rest with contacts closed).
    u : float or array, optional
        Source voltage (V), default ``params.u_src``; or the full input vector in the
        order of ``model.input_names`` (e.g. ``u_src, F_cyl_A … F_cyl_D`` of a model
        built with ``cylinder_inputs=True``). A scalar sets ``u_src`` (every
        ``u_src_<loop>`` of a ``loop_sources=True`` model) and leaves the
        per-corner cylinder inputs at 0 N (so ``F_cyl`` alone acts).
    tol : float
        Residual reduction relative to the starting residual.
    max_iter : int
        Newton iterations per continuation step.
    path : sequence of BrakeParams
        Intermediate parameter sets solved first (continuation from ``x0``); if the direct
        solve fails, a 4-step linear path in the packed parameters from ``path[-1]``
        (or from ``params`` at the guess) is tried.

    Raises
    ------
    SteadyStateError
        If Newton fails along the path.
    """
    u_vec = _input_vector(model, params, u)
    p = pack_params(params)
    x = np.asarray(model.guess_fn(u_vec, p)).ravel() if x0 is None else np.asarray(x0, float)
    its = 0
    for pp in path:
        x, k, ok, _ = _newton(model, x, u_vec, pack_params(pp), tol, max_iter)
        its += k
        if not ok:
            raise SteadyStateError("frame steady state: continuation step failed")
    x_start = x
    x, k, ok, res = _newton(model, x, u_vec, p, tol, max_iter)
    its += k
    if not ok and path:
        x, ok, k = _continue(model, x_start, u_vec, pack_params(path[-1]), p, tol, max_iter)
        its += k
    if not ok and x0 is not None:
        xg = np.asarray(model.guess_fn(u_vec, p)).ravel()
        x, k, ok, res = _newton(model, xg, u_vec, p, tol, max_iter)
        its += k
    if not ok:
        # from rest without pick-up welding (contacts closed), then continuation in e_z
        p_from = pack_params(params.replace(e_z=0.0))
        xg = np.asarray(model.guess_fn(u_vec, p_from)).ravel()
        xg, k, ok0, res = _newton(model, xg, u_vec, p_from, tol, max_iter)
        its += k
        if ok0:
            x, ok, k = _continue(model, xg, u_vec, p_from, p, tol, max_iter)
            its += k
    if not ok:
        # fold of the branch (contact snap-through): follow the damped dynamics
        x, ok = _ptc(model, x_start, u_vec, p)
        if not ok and x0 is not None:
            x, ok = _ptc(model, np.asarray(model.guess_fn(u_vec, p)).ravel(), u_vec, p)
    res = float(np.linalg.norm(np.asarray(model.f(x, u_vec, p)).ravel()))
    if not ok or not np.all(np.isfinite(x)):
        raise SteadyStateError(
            f"no steady state of model {model.name!r} found (residual {res:.3g}); start from "
            "a nearby solution (x0) or add intermediate parameter sets (path)"
        )
    fx = np.asarray(model.f(x, u_vec, p)).ravel()
    return OperatingPoint(
        model_name=model.name, x=x, u=u_vec, p=p, params=params,
        state_names=model.state_names, outputs=model.output_values(x, u_vec, p),
        residual=float(np.abs(fx).max()), iterations=its,
    )


def contacts(op: OperatingPoint) -> dict[str, dict[str, float | bool]]:
    """Per contact point (A1, A2, AZG, …): ``closed`` (bool), ``F_N`` (N), ``pen`` (m)."""
    o = op.outputs
    return {c: {"closed": bool(o[f"closed_{c}"] > 0.5), "F_N": float(o[f"F_N_{c}"]),
                "pen": float(o[f"pen_{c}"])} for c in CONTACT_POINTS}


@dataclass(frozen=True)
class FrameMode:
    """One eigenvalue of the linearised frame model with its label.

    Attributes
    ----------
    label : str
        ``lateral``, ``asym1``, ``sym1``, ``asym2``, …, ``real`` or ``other``.
    freq_hz : float
        Damped frequency Im λ / 2π (Hz), 0 for real eigenvalues.
    re, im : float
        Real part (1/s) and imaginary part (rad/s) of λ.
    pattern : tuple of float
        Own-side lateral motion (s_A, s_B, s_C, s_D) at the outward endpieces, max 1.
    lateral_share : float
        Kinetic-energy share of the magnets' lateral translation.
    """

    label: str
    freq_hz: float
    re: float
    im: float
    pattern: tuple[float, ...]
    lateral_share: float

    def as_dict(self) -> dict:
        """JSON-ready dict (stable keys: label, freq_hz, re, im, pattern)."""
        return {"label": self.label, "freq_hz": self.freq_hz, "re": self.re, "im": self.im,
                "pattern": list(self.pattern), "lateral_share": self.lateral_share}


def _label_from(model: SymbolicModel, A: np.ndarray, lam: np.ndarray, V: np.ndarray,
                f_max: float) -> list[FrameMode]:
    nq = model.info["n_q"]
    T = model.info["maps"]
    K = np.diag(np.asarray(model.info["reduced"].omega) ** 2)
    Ks = -(A[nq:2 * nq, :nq] + K)
    Ks = 0.5 * (Ks + Ks.T)
    Y1r = np.vstack([T[f"{j}1"][1] for j in MAGNETS])
    Ycr = np.vstack([T[f"{j}_c"][1] for j in MAGNETS])
    mj = model.info["frame_preset"].geometry.magnet_mass
    osc = [i for i in range(len(lam)) if lam[i].imag > 1e-6 and lam[i].imag / (2 * np.pi) < f_max]
    modes: list[FrameMode] = []
    if osc:
        Vq = V[:nq, osc]
        Y1c, Ycc = Y1r @ Vq, Ycr @ Vq
        both = np.vstack([Y1c, Ycc])
        ref = both[np.argmax(np.abs(both), axis=0), np.arange(len(osc))]
        ph = np.conj(ref) / np.maximum(np.abs(ref), 1e-300)
        Y1, Yc = (Y1c * ph).real, (Ycc * ph).real
        kin = np.sum(np.abs(Vq) ** 2, axis=0)
        lat = mj * np.sum(np.abs(Ycc) ** 2, axis=0) / np.maximum(kin, 1e-300)
        uf = np.einsum("ij,ij->j", Vq.conj(), K @ Vq).real
        us = np.einsum("ij,ij->j", Vq.conj(), Ks @ Vq).real
        strain = uf / np.maximum(np.abs(uf) + np.abs(us), 1e-300)
        f = lam[osc].imag / (2 * np.pi)
        infos = label_modes(f, Y1, Yc, lat, strain)
        for info in infos:
            lv = lam[osc[info.index]]
            modes.append(FrameMode(info.label, info.freq_hz, float(lv.real), float(lv.imag),
                                   info.pattern, info.lateral_share))
    for i in range(len(lam)):
        if abs(lam[i].imag) <= 1e-6:
            modes.append(FrameMode("real", 0.0, float(lam[i].real), 0.0, (), 0.0))
        elif lam[i].imag / (2 * np.pi) >= f_max:
            modes.append(FrameMode("other", float(lam[i].imag / (2 * np.pi)),
                                   float(lam[i].real), float(lam[i].imag), (), 0.0))
    return modes


def frame_modes(model: SymbolicModel, op: OperatingPoint, f_max: float = F_MAX_LABEL,
                A: np.ndarray | None = None) -> list[FrameMode]:
    """Labelled eigenvalues of the linearisation at ``op`` (one entry per pair, Im ≥ 0).

    Parameters
    ----------
    model : SymbolicModel
        A ``four-magnet`` model.
    op : OperatingPoint
        Steady state (:func:`frame_steady_state`).
    f_max : float
        Oscillatory modes above this frequency (Hz) are ``other`` (contact modes).
    A : array, optional
        System matrix if already computed.
    """
    if A is None:
        A = np.asarray(model.jacobians(op.x, op.u, op.p)[0])
    lam, V = sla.eig(A)
    return _label_from(model, A, lam, V, f_max)


def mode_by_label(modes: Sequence[FrameMode], label: str) -> FrameMode | None:
    """The mode with ``label`` (None if absent)."""
    for m in modes:
        if m.label == label:
            return m
    return None


def mode_nudge(model: SymbolicModel, op: OperatingPoint, label: str = "asym2",
               amplitude: float = 1e-4) -> np.ndarray:
    """Displacement/velocity perturbation (length ``model.n_states``) along a mode.

    The real part of the labelled mode's eigenvector, phased and scaled so the lateral
    displacement of the outward endpiece A1 is ``amplitude`` (m); only the frame
    coordinates and rates are perturbed (fluxes and any actuator states stay at ``op``).
    The same construction as the braking manoeuvre's initial nudge
    (plant/frame/manoeuvre.py). Zero if the label is absent.
    """
    A = np.asarray(model.jacobians(op.x, op.u, op.p)[0])
    lam, V = np.linalg.eig(A)
    target = mode_by_label(frame_modes(model, op, A=A), label)
    dx = np.zeros(model.n_states)
    if target is None or amplitude == 0:
        return dx
    k = int(np.argmin(np.abs(lam - complex(target.re, target.im))))
    nq = model.info["n_q"]
    t_a1 = np.asarray(model.info["maps"]["A1"][1])
    vec = V[:, k]
    y = t_a1 @ vec[:nq]
    vec = (vec * np.conj(y) / abs(y)).real
    dx[: 2 * nq] = amplitude * vec[: 2 * nq] / abs(t_a1 @ vec[:nq])
    return dx


def speed_sweep(
    model: SymbolicModel,
    params: BrakeParams,
    speeds: Sequence[float],
    progress: Callable[[int], None] | None = None,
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
        op = frame_steady_state(model, pv, x0=x, path=(prev,) if prev is not None else ())
        x, prev = op.x, pv
        o = op.outputs
        rows.append({
            "v": float(v), "mu": float(o["mu_A1"]), "modes": frame_modes(model, op),
            "contacts": contacts(op),
            "outputs": {n: float(o[n]) for n in ("F_B", "F_B_A", "F_B_C", "F_N_total")},
        })
        if progress:
            progress(k)
    return rows


def contact_sweep(
    model: SymbolicModel,
    params: BrakeParams,
    mu_values: Sequence[float],
    e_z_values: Sequence[float],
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


def _batched_newton(F, x, U, P, tol=1e-10, max_iter=40, f_only=None):
    """Damped Newton on columns: F maps (X, U, P) -> (f, J stacked horizontally).

    ``f_only`` (mapped right-hand side) enables a per-column backtracking line search
    (residual must decrease), which keeps each column on its own branch next to contact
    folds instead of jumping to a spurious root.
    """
    n, m = x.shape
    done = np.zeros(m, bool)
    res0 = None
    for _ in range(max_iter):
        fx, Jh = F(x, U, P)
        fx = np.asarray(fx)
        J = np.asarray(Jh).reshape(n, m, n).transpose(1, 0, 2)
        res = np.linalg.norm(fx, axis=0)
        if res0 is None:
            res0 = np.maximum(res, 1.0)
        done = (res <= tol * res0) | (res < _ATOL)
        if done.all():
            break
        step = np.linalg.solve(J, fx.T[:, :, None])[:, :, 0].T
        step[:, done] = 0.0
        if f_only is None:
            x = x - step
            continue
        lam = np.ones(m)
        for _ in range(10):
            xt = x - lam * step
            rt = np.linalg.norm(np.asarray(f_only(xt, U, P)), axis=0)
            bad = ~(np.isfinite(rt) & (rt <= (1 - 1e-4 * lam) * res)) & ~done
            if not bad.any():
                break
            lam[bad] *= 0.5
        x = xt
    fx, Jh = F(x, U, P)
    res = np.linalg.norm(np.asarray(fx), axis=0)
    return x, (res <= 1e-6 * res0) | (res < 10 * _ATOL), np.asarray(Jh)


def stability_map(
    model: SymbolicModel,
    params: BrakeParams,
    speeds: Sequence[float],
    e_z_values: Sequence[float],
    labels: Sequence[str] = ("asym2", "sym1"),
    progress: Callable[[int], None] | None = None,
    max_dv: float = 0.5,
    max_dez: float = 0.05e-3,
    saddle_tol: float = 20.0,
    threads: int = 2,
) -> dict:
    """Max real part of the eigenvalues over a speed–e_z grid (Fig. 6.5).

    Vectorised: for each speed the steady states of all e_z columns are solved together
    by Newton with ``casadi.Function.map`` over the parameter columns (warm-started from
    the previous speed, continuation in speed from the first, fastest speed); columns
    where that fails (a contact snapping open) go through :func:`frame_steady_state`'s
    fallback chain; then the eigenvalues of every point. The continuation takes substeps of
    at most ``max_dv`` (m/s) and ``max_dez`` (m) between grid points, so coarse grids stay
    on the branch the brake follows (a big jump can land on the unstable middle branch of
    a contact fold, which shows up as a large positive real eigenvalue). ``threads``
    casadi threads evaluate the mapped functions (``Function.map(n, "thread", threads)``).

    Returns
    -------
    dict
        ``speeds`` (m/s), ``e_z`` (m), ``max_re`` (n_v × n_e, all modes below
        :data:`F_MAX_LABEL`; NaN where no steady state was found), ``re_<label>`` for each
        label (``labels=()`` skips the eigenvectors: eigenvalues only, ~3× faster),
        ``converged`` (bool grid), ``F_N_total`` (N) and ``F_B`` (N) grids.
    """
    speeds, ez = np.asarray(speeds, float), np.asarray(e_z_values, float)
    ne = len(ez)
    nt = max(1, min(threads, ne))
    par = ("thread", nt) if nt > 1 else ("serial",)
    Fm = model.f_and_dfdx.map(ne, *par)
    fm = model.f.map(ne, *par)
    Jm = model.jacobians.map(ne, *par)
    hsel = model.output_fn(["F_N_total", "F_B"]).map(ne, *par)
    iv, ie = PARAM_NAMES.index("v"), PARAM_NAMES.index("e_z")
    base = pack_params(params)
    U = np.full((1, ne), float(params.u_src))
    # first column: continuation in e_z at the first speed, one point at a time
    p0 = params.replace(v=float(speeds[0]))
    X = np.zeros((model.n_states, ne))
    x, e_prev = None, None
    for k, e in enumerate(ez):
        if e_prev is not None:  # substeps of <= max_dez keep the continuation on its branch
            n_sub = int(np.ceil(abs(e - e_prev) / max_dez))
            for e_s in np.linspace(e_prev, e, n_sub + 1)[1:-1]:
                x = frame_steady_state(model, p0.replace(e_z=float(e_s)), x0=x).x
        op = frame_steady_state(model, p0.replace(e_z=float(e)), x0=x)
        X[:, k] = x = op.x
        e_prev = e
    out = {"speeds": speeds, "e_z": ez, "max_re": np.full((len(speeds), ne), np.nan),
           "converged": np.zeros((len(speeds), ne), bool),
           "F_N_total": np.full((len(speeds), ne), np.nan),
           "F_B": np.full((len(speeds), ne), np.nan)}
    for lab in labels:
        out[f"re_{lab}"] = np.full((len(speeds), ne), np.nan)
    for i, v in enumerate(speeds):
        P = np.repeat(base[:, None], ne, axis=1)
        P[ie, :] = ez
        if i > 0:  # continuation substeps in speed (no eigenvalues there)
            n_sub = int(np.ceil(abs(v - speeds[i - 1]) / max_dv))
            for v_s in np.linspace(speeds[i - 1], v, n_sub + 1)[1:-1]:
                P[iv, :] = v_s
                X_s, ok_s, _ = _batched_newton(Fm, X, U, P, f_only=fm)
                X[:, ok_s] = X_s[:, ok_s]
        P[iv, :] = v
        X_prev = X.copy()
        X, ok, J_last = _batched_newton(Fm, X, U, P, f_only=fm)
        fixed = np.nonzero(~ok)[0]  # columns for the fallback chain
        for k in fixed:  # contact snap-through: full fallback chain
            try:
                opk = frame_steady_state(model, params.replace(v=float(v), e_z=float(ez[k])),
                                         x0=X_prev[:, k])
                X[:, k], ok[k] = opk.x, True
            except SteadyStateError:
                X[:, k] = X_prev[:, k]
        if len(fixed):  # their Jacobian is not the one of the batched Newton
            J_last = np.asarray(Jm(X, U, P)[0])
        A_all = J_last.reshape(model.n_states, ne, model.n_states)
        # a large positive real part (beyond any physical mode, saddle_tol) marks a spurious
        # root of the undamped batched Newton next to a contact fold: re-solve those points
        # one by one with the damped Newton / fallback chain from the previous speed
        lam_all = np.linalg.eigvals(np.ascontiguousarray(A_all.transpose(1, 0, 2)))
        re_max = np.where(np.abs(lam_all.imag) / (2 * np.pi) < F_MAX_LABEL, lam_all.real,
                          -np.inf).max(axis=1)
        redo = np.nonzero(ok & (re_max > saddle_tol))[0]
        for k in redo:
            try:
                opk = frame_steady_state(model, params.replace(v=float(v), e_z=float(ez[k])),
                                         x0=X_prev[:, k])
                X[:, k] = opk.x
            except SteadyStateError:
                ok[k] = False
        if len(redo):
            A_all = np.asarray(Jm(X, U, P)[0]).reshape(model.n_states, ne, model.n_states)
            hv = np.asarray(hsel(X, U, P))
            out["F_N_total"][i], out["F_B"][i] = hv[0], hv[1]
            out["converged"][i] = ok
        hv = np.asarray(hsel(X, U, P))
        out["F_N_total"][i], out["F_B"][i] = hv[0], hv[1]
        out["converged"][i] = ok
        A_stack = np.ascontiguousarray(A_all.transpose(1, 0, 2))
        if labels:
            for k in range(ne):
                lam, V = sla.eig(A_stack[k])
                sel = np.abs(lam.imag) / (2 * np.pi) < F_MAX_LABEL
                out["max_re"][i, k] = float(np.max(lam.real[sel]))
                modes = _label_from(model, A_stack[k], lam, V, F_MAX_LABEL)
                for lab in labels:
                    mm = mode_by_label(modes, lab)
                    out[f"re_{lab}"][i, k] = mm.re if mm else np.nan
        else:  # eigenvalues only, one vectorised LAPACK call for the whole column
            lam = lam_all if not len(redo) else np.linalg.eigvals(A_stack)
            re = np.where(np.abs(lam.imag) / (2 * np.pi) < F_MAX_LABEL, lam.real, -np.inf)
            out["max_re"][i] = re.max(axis=1)
        bad = ~out["converged"][i]
        out["max_re"][i, bad] = np.nan
        for lab in labels:
            out[f"re_{lab}"][i, bad] = np.nan
        if progress:
            progress(i)
    return out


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
        for v in speeds:
            pv = params.replace(v=float(v), e_z=float(e_z))
            op = frame_steady_state(model, pv, x0=x, path=(prev,) if prev else ())
            x, prev = op.x, pv
            rows.append({"v": float(v), "F_N_total": float(op.outputs["F_N_total"]),
                         "F_B": float(op.outputs["F_B"])})
        out[name] = rows
    if "original" in out:
        for rows in out.values():
            for r, r0 in zip(rows, out["original"]):
                r["F_B_rel"] = r["F_B"] / r0["F_B"]
    return out
