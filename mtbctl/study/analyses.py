"""The shipped point analyses of studies, and the chunk-wise steady-state prefill.

- ``steady_state``: the steady state (operating point) and its outputs (F_B, F_N ...).
- ``eig``: eigenvalues of the exact AD linearisation at the steady state: the largest
  real part, and real part, frequency and a label for every mode.

They register into :mod:`mtbctl.study.registry`. Adding one takes a function and one
:func:`~mtbctl.study.registry.register_analysis` call; an analysis that can evaluate a
whole chunk at once (a vectorised eigenvalue map) passes ``batch=`` and the chunk runner
uses it instead of the point-wise loop.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import lru_cache
from typing import Any

import numpy as np

from mtbctl.study.registry import PLANT_ERRORS, Outputs, PointContext, register_analysis
from plant.batch import batch_linearize
from plant.eigen import REAL_TOL, label_eigenvalues, label_eigenvalues_batch
from plant.operating_point import OperatingPoint
from plant.symbolic import SymbolicModel, pack_params

__all__ = ["label_modes", "prefill_steady_states"]


_COND_MAX = 1e12
"""Largest accepted condition number of df/dx at a steady state (as find_steady_state)."""


def prefill_steady_states(contexts: Sequence[PointContext]) -> int:
    """Vectorised steady states and system matrices for a chunk (:mod:`plant.batch`).

    Contexts are grouped by model; each group is solved by one mapped casadi call
    (unrolled Newton from the model's guess, exact AD Jacobians). Where it converged and
    the Jacobian is regular (condition number <= 1e12, the acceptance test of
    :func:`~plant.operating_point.find_steady_state`) the context's ``operating_point``
    and ``A`` are filled in; the other points keep the robust point-wise solver
    (damped Newton, voltage continuation), which also reports their failure.

    Returns
    -------
    int
        Number of points filled in.
    """
    groups: dict[int, list[PointContext]] = {}
    for ctx in contexts:
        if "operating_point" not in ctx.__dict__:
            groups.setdefault(id(ctx.model), []).append(ctx)
    filled = 0
    for group in groups.values():
        model = group[0].model
        P = np.stack([pack_params(c.params) for c in group], axis=1)
        U = np.array([c.params.u_src for c in group])
        if model.n_inputs != 1:
            continue
        res = batch_linearize(model, P, U, fallback=False)
        A = res.matrices()[0]
        ok = res.ok.copy()
        if ok.any():
            ok[ok] = np.linalg.cond(A[ok]) <= _COND_MAX
        good = np.flatnonzero(ok)
        if good.size == 0:
            continue
        X, Ug, Pg = res.x[good].T, U[good][None, :], P[:, good]
        h_map, f_map = _mapped_h_f(model, good.size)
        Y = np.asarray(h_map(X, Ug, Pg))
        resid = np.abs(np.asarray(f_map(X, Ug, Pg))).max(axis=0)
        names = model.output_names
        for j, k in enumerate(good):
            c = group[k]
            c.__dict__["operating_point"] = OperatingPoint(
                model_name=model.name, x=res.x[k], u=U[k:k + 1], p=P[:, k],
                params=c.params, state_names=model.state_names,
                outputs=dict(zip(names, Y[:, j].tolist())), residual=float(resid[j]),
                iterations=0)
            c.__dict__["A"] = A[k]
            filled += 1
    return filled


@lru_cache(maxsize=64)
def _mapped_h_f(model: SymbolicModel, n: int) -> tuple:
    """Outputs h and right-hand side f mapped over ``n`` points (cached per model)."""
    return model.h.map(n), model.f.map(n)


# --- mode labelling -------------------------------------------------------------------


def label_modes(model: SymbolicModel, A: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Eigenvalues of ``A`` with a label for each (the one labelling call of the study
    layer; it delegates to :func:`plant.eigen.label_eigenvalues`).

    Labels are ``real`` for real eigenvalues and otherwise the model's symmetry pattern
    (``oscillatory`` for one magnet, ``symmetric``/``asymmetric`` for two, the four-magnet
    patterns from ``model.info.sign_patterns``): from exactly decoupled symmetry blocks
    where the matrix allows it (right also for coinciding modes, e.g. parallel wiring),
    else by projecting the eigenvectors on the pattern subspaces.

    Returns
    -------
    eigvals : numpy.ndarray
        Eigenvalues (1/s).
    labels : list of str
        One label per eigenvalue.
    """
    lab = label_eigenvalues(A, model)
    return lab.values, [e.label for e in lab.eigenvalues]


# --- shipped analyses -------------------------------------------------------------------


def _steady_state(ctx: PointContext, options: Mapping[str, Any]) -> Outputs:
    op = ctx.operating_point
    names = options.get("outputs") or [n for n in op.outputs if not n.startswith("P_")]
    out: Outputs = {f"steady_state.{n}": float(op.outputs[n]) for n in names}
    if options.get("states", True):
        out.update({f"steady_state.x.{n}": float(v) for n, v in op.as_dict().items()})
    out["steady_state.residual"] = float(op.residual)
    return out


def _eig_outputs(vals: np.ndarray, labels: Sequence[str],
                 options: Mapping[str, Any]) -> Outputs:
    keep = [k for k, lam in enumerate(vals) if lam.imag >= 0.0]   # one per conjugate pair
    keep.sort(key=lambda k: (-vals[k].real, vals[k].imag))
    re = [float(vals[k].real) for k in keep]
    freq = [float(vals[k].imag / (2 * np.pi)) for k in keep]
    lab = [labels[k] for k in keep]
    osc = [r for r, f in zip(re, freq) if f > 0.0]
    out: Outputs = {
        "eig.max_re": float(np.max(vals.real)),
        "eig.max_re_osc": float(max(osc)) if osc else float("nan"),
        "eig.stable": float(np.max(vals.real) < 0.0),
        "eig.re": re,
        "eig.freq_hz": freq,
        "eig.label": lab,
    }
    seen: dict[str, int] = {}
    for r, f, name in zip(re, freq, lab):
        if name == "real" and not options.get("real_modes", False):
            continue
        seen[name] = seen.get(name, 0) + 1
        key = name if seen[name] == 1 else f"{name}#{seen[name]}"
        out[f"eig.mode.{key}.re"] = r
        out[f"eig.mode.{key}.freq_hz"] = f
    return out


def _eig(ctx: PointContext, options: Mapping[str, Any]) -> Outputs:
    vals, labels = label_modes(ctx.model, ctx.A)
    return _eig_outputs(vals, labels, options)


def _eig_batch(contexts: Sequence[PointContext],
               options: Mapping[str, Any]) -> list[Outputs | Exception]:
    """Vectorised ``eig``: stacked system matrices labelled per model in one call
    (:func:`plant.eigen.label_eigenvalues_batch`, the batch form of the labelling)."""
    outs: list[Outputs | Exception | None] = [None] * len(contexts)
    groups: dict[int, list[int]] = {}
    for i, c in enumerate(contexts):
        try:
            c.A  # noqa: B018  (point-wise fallback for points the batch could not solve)
        except PLANT_ERRORS as exc:
            outs[i] = exc
            continue
        groups.setdefault(id(c.model), []).append(i)
    for idx in groups.values():
        model = contexts[idx[0]].model
        lab = label_eigenvalues_batch(np.stack([contexts[i].A for i in idx]), model)
        for row, i in enumerate(idx):
            vals = lab.values[row]
            labels = [lab.names[k] if _is_complex(v) else "real"
                      for v, k in zip(vals, lab.pattern[row])]
            outs[i] = _eig_outputs(vals, labels, options)
    return outs  # type: ignore[return-value]


def _is_complex(lam: complex) -> bool:
    return abs(lam.imag) > REAL_TOL * max(1.0, abs(lam))


def _check_outputs(model: SymbolicModel, options: Mapping[str, Any]) -> str | None:
    unknown = [n for n in options.get("outputs", []) if n not in model.output_names]
    if unknown:
        return (f"output(s) {unknown} do not exist in model {model.name!r}; available: "
                + ", ".join(n for n in model.output_names if not n.startswith("P_")))
    return None


register_analysis(
    "steady_state", _steady_state,
    "steady state and its outputs (F_B, F_N, i ...; SI units) and states",
    options={"outputs": [], "states": True}, needs=("steady_state",), check=_check_outputs,
)
register_analysis(
    "eig", _eig,
    "eigenvalues of the linearisation at the steady state: max Re, per-mode Re, "
    "frequency (Hz) and label",
    options={"real_modes": False}, needs=("steady_state",), batch=_eig_batch,
)
