"""Stability map of the ``four-magnet`` frame model over a speed–e_z grid (Fig. 6.5):
vectorised Newton + eigenvalues over a grid column with ``casadi.Function.map``."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import scipy.linalg as sla
from numpy.typing import ArrayLike

from plant.errors import SteadyStateError
from plant.evaluator import evaluator
from plant.frame.linear_modes import F_MAX_LABEL, label_eigen, mode_by_label
from plant.frame.steady import RESIDUAL_ATOL, frame_steady_state
from plant.newton import batched_newton
from plant.params import BrakeParams
from plant.symbolic import PARAM_NAMES, SymbolicModel, pack_params

__all__ = ["stability_map"]


def _batched_newton(F, x, U, P, tol=1e-10, max_iter=40, f_only=None):
    """:func:`plant.newton.batched_newton` with the frame's absolute residual."""
    return batched_newton(F, x, U, P, tol=tol, atol=RESIDUAL_ATOL, max_iter=max_iter,
                          f_only=f_only)


def stability_map(
    model: SymbolicModel,
    params: BrakeParams,
    speeds: ArrayLike,
    e_z_values: ArrayLike,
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
    speeds = np.asarray(speeds, float)
    ez = np.asarray(e_z_values, float)
    ne = len(ez)
    nt = max(1, min(threads, ne))
    par = ("thread", nt) if nt > 1 else ("serial",)
    ev = evaluator(model)
    Fm: Any
    fm: Any
    Jm: Any
    hsel: Any
    if ev is not None:  # compiled f, exact Jacobian through the local form, numpy rows
        Fm, fm = ev.f_and_jac_columns, ev.f_columns

        def Jm(X, U, P):
            return (ev.jac_columns(X, U, P),)

        def hsel(X, U, P):
            return ev.outputs_columns(["F_N_total", "F_B"], X, U, P)
    else:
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
    out: dict[str, Any] = {
           "speeds": speeds, "e_z": ez, "max_re": np.full((len(speeds), ne), np.nan),
           "converged": np.zeros((len(speeds), ne), bool),
           "F_N_total": np.full((len(speeds), ne), np.nan),
           "F_B": np.full((len(speeds), ne), np.nan)}
    for lab in labels:
        out[f"re_{lab}"] = np.full((len(speeds), ne), np.nan)
    # secant predictor along the speed: the solution at the grid speed before the last
    # and which columns came straight from the batched Newton at both speeds
    hist: tuple[np.ndarray, np.ndarray] | None = None
    prev_direct = np.zeros(ne, dtype=bool)
    for i, v in enumerate(speeds):
        P = np.repeat(base[:, None], ne, axis=1)
        P[ie, :] = ez
        n_sub = 1
        if i > 0:  # continuation substeps in speed (no eigenvalues there)
            n_sub = int(np.ceil(abs(v - speeds[i - 1]) / max_dv))
            for v_s in np.linspace(speeds[i - 1], v, n_sub + 1)[1:-1]:
                P[iv, :] = v_s
                X_s, ok_s, _ = _batched_newton(Fm, X, U, P, f_only=fm)
                X[:, ok_s] = X_s[:, ok_s]
        P[iv, :] = v
        X_prev = X.copy()
        X_start = X
        if hist is not None and n_sub == 1 and hist[1].any():
            w = (v - speeds[i - 1]) / (speeds[i - 1] - speeds[i - 2])
            X_start = X.copy()
            sm = hist[1]
            X_start[:, sm] += w * (X[:, sm] - hist[0][:, sm])
        X, ok, J_last = _batched_newton(Fm, X_start, U, P, f_only=fm)
        direct = ok.copy()
        fixed = np.nonzero(~ok)[0]  # columns for the fallback chain
        for k in fixed.tolist():  # contact snap-through: full fallback chain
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
        for k in redo.tolist():
            try:
                opk = frame_steady_state(model, params.replace(v=float(v), e_z=float(ez[k])),
                                         x0=X_prev[:, k])
                X[:, k] = opk.x
            except SteadyStateError:
                ok[k] = False
        if len(redo):
            A_all = np.asarray(Jm(X, U, P)[0]).reshape(model.n_states, ne, model.n_states)
        direct[redo] = False
        hist = (X_prev, direct & prev_direct) if n_sub == 1 else None
        prev_direct = direct
        hv = np.asarray(hsel(X, U, P))
        out["F_N_total"][i], out["F_B"][i] = hv[0], hv[1]
        out["converged"][i] = ok
        A_stack = np.ascontiguousarray(A_all.transpose(1, 0, 2))
        if labels:
            for k in range(ne):
                lam, V = sla.eig(A_stack[k])
                sel = np.abs(lam.imag) / (2 * np.pi) < F_MAX_LABEL
                out["max_re"][i, k] = float(np.max(lam.real[sel]))
                modes = label_eigen(model, A_stack[k], lam, V, F_MAX_LABEL)
                for lab in labels:
                    mm = mode_by_label(modes, lab)
                    out[f"re_{lab}"][i, k] = mm.re if mm else np.nan
        else:  # eigenvalues only, one vectorised LAPACK call for the whole column
            lam = lam_all
            if len(redo):
                lam = lam_all.copy()
                lam[redo] = np.linalg.eigvals(A_stack[redo])
            re = np.where(np.abs(lam.imag) / (2 * np.pi) < F_MAX_LABEL, lam.real, -np.inf)
            out["max_re"][i] = re.max(axis=1)
        bad = ~out["converged"][i]
        out["max_re"][i, bad] = np.nan
        for lab in labels:
            out[f"re_{lab}"][i, bad] = np.nan
        if progress:
            progress(i)
    return out
