"""Stability maps over any two parameters, vectorised with :mod:`plant.batch`.

:func:`stability_map` evaluates a (ny, nx) grid of steady states, labelled eigenvalues
and criteria in chunks (with an optional progress callback), e.g. Fig. 4.4: k_mu against
d_rot, C_rot, l, a and mu_G.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant.errors import ParameterError
from plant.grid import param_grid
from plant.params import BrakeParams
from plant.progress import ProgressFn
from plant.sweep import GridEvaluation, evaluate_grid
from plant.symbolic import SymbolicModel

__all__ = ["StabilityMap", "stability_map"]


@dataclass(frozen=True)
class StabilityMap:
    """Stability over a grid of two parameters.

    Attributes
    ----------
    x_name, y_name : str
        Axis names.
    x, y : numpy.ndarray
        Axis values (nx,), (ny,).
    max_re : numpy.ndarray
        Largest real part of all eigenvalues, shape (ny, nx) (NaN: no steady state).
    mode_max_re : dict of str to numpy.ndarray
        Per pattern, the largest real part of its oscillatory eigenvalues.
    criteria : dict of str to numpy.ndarray
        Thesis ``monotone`` and ``oscillatory`` criteria, shape (ny, nx).
    ok : numpy.ndarray of bool
        Steady state found.
    """

    x_name: str
    y_name: str
    x: np.ndarray
    y: np.ndarray
    max_re: np.ndarray
    mode_max_re: dict
    criteria: dict
    ok: np.ndarray

    @property
    def stable(self) -> np.ndarray:
        """True where every eigenvalue has a negative real part."""
        return self.max_re < 0

    @property
    def stable_fraction(self) -> float:
        """Share of the (ok) points that are stable."""
        return float(np.mean(self.stable[self.ok])) if np.any(self.ok) else float("nan")

    def border_y(self, key: str = "max_re") -> np.ndarray:
        """For each x, the y values where ``max_re`` (or a mode's) changes sign.

        Linear interpolation between grid points; returns an (nx,) array of the first
        crossing (NaN where there is none).
        """
        Z = self.max_re if key == "max_re" else self.mode_max_re[key]
        out = np.full(self.x.size, np.nan)
        for j in range(self.x.size):
            z = Z[:, j]
            s = np.flatnonzero(np.isfinite(z[:-1]) & np.isfinite(z[1:]) & (z[:-1] * z[1:] < 0))
            if s.size:
                i = s[0]
                out[j] = self.y[i] - z[i] * (self.y[i + 1] - self.y[i]) / (z[i + 1] - z[i])
        return out

    def as_dict(self) -> dict:
        """JSON-ready dict (axes, max_re, stable, criteria) in (ny, nx) nested lists;
        ``stable`` is ``None`` and ``max_re`` NaN where no steady state was found
        (``n_failed`` points), which ``stable_fraction`` leaves out."""
        stable = [[bool(s) if k else None for s, k in zip(row_s, row_ok)]
                  for row_s, row_ok in zip(self.stable, self.ok)]
        return {
            "x": {"name": self.x_name, "values": self.x.tolist()},
            "y": {"name": self.y_name, "values": self.y.tolist()},
            "max_re": self.max_re.tolist(),
            "stable": stable,
            "n_failed": int(np.count_nonzero(~self.ok)),
            "mode_max_re": {k: v.tolist() for k, v in self.mode_max_re.items()},
            "criteria": {k: v.tolist() for k, v in self.criteria.items()},
            "stable_fraction": self.stable_fraction,
        }


def stability_map(
    model: SymbolicModel,
    params: BrakeParams,
    x: tuple[str, np.ndarray],
    y: tuple[str, np.ndarray],
    progress: ProgressFn | None = None,
    chunk: int = 20_000,
) -> StabilityMap:
    """Stability map of ``model`` over ``x = (name, values)`` and ``y = (name, values)``.

    Parameters
    ----------
    model : SymbolicModel
    params : BrakeParams
        Base parameters.
    x, y : tuple of (str, array_like)
        Axis names (fields or pseudo axes such as ``d_rot``) and values.
    progress : ProgressFn, optional
        ``progress(done, total, label)`` in points after each chunk (:mod:`plant.progress`).
    chunk : int
        Points per vectorised call.

    Raises
    ------
    ParameterError
        Equal axis names, unknown names or bad values (see :func:`plant.grid.param_grid`).
    """
    (xn, xv), (yn, yv) = x, y
    if xn == yn:
        raise ParameterError(f"the two axes of a map must differ, got {xn!r} twice")
    xv, yv = np.asarray(xv, dtype=float), np.asarray(yv, dtype=float)
    grid = param_grid(params, {yn: yv, xn: xv})  # (ny, nx), y slow
    ev: GridEvaluation = evaluate_grid(model, grid, progress=progress, chunk=chunk)
    shape = (yv.size, xv.size)
    modes = {k: ev.labels.max_real(k).reshape(shape) for k in ev.labels.names}
    crit = {k: np.asarray(v).reshape(shape) for k, v in ev.criteria.items()}
    return StabilityMap(
        xn, yn, xv, yv, ev.labels.max_real().reshape(shape), modes, crit,
        ev.batch.ok.reshape(shape),
    )
