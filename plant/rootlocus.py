"""Root loci over any parameter with continuous tracks.

Eigenvalues at successive parameter values are matched by the Hungarian algorithm
(:func:`scipy.optimize.linear_sum_assignment`) on their distances, with a penalty for a
change of symmetry pattern, so a track follows one mode through the sweep even where
pairs cross or coincide (the parallel double model).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from plant.eigen import REAL_TOL
from plant.errors import ParameterError
from plant.grid import param_grid
from plant.params import BrakeParams
from plant.sweep import evaluate_grid
from plant.symbolic import SymbolicModel

__all__ = ["RootLocus", "root_locus", "track_eigenvalues"]


@dataclass(frozen=True)
class RootLocus:
    """Continuous eigenvalue tracks over a parameter.

    Attributes
    ----------
    param : str
        Swept parameter.
    values : numpy.ndarray
        Parameter values, shape (n_values,).
    tracks : numpy.ndarray
        Eigenvalues, shape (n_values, n_states); column j is one continuous track.
    patterns : numpy.ndarray of str
        Pattern name of each track point, same shape.
    labels : numpy.ndarray of str
        ``"real"`` or the pattern name, same shape.
    """

    param: str
    values: np.ndarray
    tracks: np.ndarray
    patterns: np.ndarray
    labels: np.ndarray

    def as_dict(self) -> dict:
        """JSON-ready dict: param, values, tracks [{pattern, re, im, label}]."""
        return {
            "param": self.param,
            "values": self.values.tolist(),
            "tracks": [
                {
                    "pattern": str(self.patterns[0, j]),
                    "re": self.tracks[:, j].real.tolist(),
                    "im": self.tracks[:, j].imag.tolist(),
                    "label": self.labels[:, j].tolist(),
                }
                for j in range(self.tracks.shape[1])
            ],
        }


def track_eigenvalues(
    values: np.ndarray, pattern: np.ndarray | None = None, penalty: float = 1e6
) -> tuple[np.ndarray, np.ndarray]:
    """Reorder each row of ``values`` so that columns form continuous tracks.

    Parameters
    ----------
    values : numpy.ndarray
        Eigenvalue sets, shape (n_steps, n).
    pattern : numpy.ndarray, optional
        Pattern index of each eigenvalue (same shape); a change of pattern costs
        ``penalty`` times the largest eigenvalue magnitude.
    penalty : float
        Relative cost of a pattern change.

    Returns
    -------
    tracks, pattern : numpy.ndarray
        The reordered eigenvalues and patterns.
    """
    vals = np.array(values, dtype=complex)
    pats = np.zeros(vals.shape, dtype=int) if pattern is None else np.array(pattern)
    out_v, out_p = vals.copy(), pats.copy()
    last = next((k for k in range(len(vals)) if np.all(np.isfinite(vals[k]))), None)
    if last is None:
        return out_v, out_p
    for k in range(last + 1, len(vals)):
        prev, prev_p = out_v[last], out_p[last]  # last set with a steady state
        cur, cur_p = vals[k], pats[k]
        if not np.all(np.isfinite(cur)):
            continue
        last = k
        cost = np.abs(prev[:, None] - cur[None, :])
        scale = max(1.0, float(np.max(np.abs(cur))))
        cost = cost + penalty * scale * (prev_p[:, None] != cur_p[None, :])
        rows, cols = linear_sum_assignment(cost)
        order = cols[np.argsort(rows)]
        out_v[k] = cur[order]
        out_p[k] = cur_p[order]
    return out_v, out_p


def root_locus(
    model: SymbolicModel, params: BrakeParams, param: str, values
) -> RootLocus:
    """Eigenvalue tracks of ``model`` over ``param`` (vectorised, tracked).

    Raises
    ------
    ParameterError
        Fewer than two values, non-finite or out-of-range values, unknown names.
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 1 or values.size < 2:
        raise ParameterError("a root locus needs at least two parameter values")
    ev = evaluate_grid(model, param_grid(params, {param: values}))
    lab = ev.labels
    # start from the first row with a steady state, ordered by pattern, Re, Im
    k0 = next((k for k in range(len(values)) if np.all(np.isfinite(lab.values[k]))), 0)
    first = np.lexsort((-lab.values[k0].imag, -lab.values[k0].real, lab.pattern[k0]))
    tracks, pats = track_eigenvalues(lab.values[:, first], lab.pattern[:, first])
    names = np.array(lab.names, dtype=object)[pats]
    cplx = np.abs(tracks.imag) > REAL_TOL * np.maximum(1.0, np.abs(tracks))
    labels = np.where(cplx, names, "real")
    return RootLocus(param, values, tracks, names.astype(str), labels.astype(str))
