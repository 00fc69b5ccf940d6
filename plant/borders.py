"""Stability borders along one parameter: bracket on a scan, then brentq.

A border is a zero of a criterion of :mod:`plant.sweep` (``oscillatory``, ``monotone``,
``a22``, ``mode:<pattern>``, ``max-re``) along one parameter axis. The criterion is
scanned on a grid (vectorised), every sign change is bracketed and refined with
:func:`scipy.optimize.brentq`.

Use ``mode:<pattern>`` (max Re λ of the labelled mode) where two oscillatory pairs can
coincide (the parallel double model with identical magnets): there the Hurwitz minor
H_(n-1) has a double zero that touches the axis without changing sign, and a scan on it
would miss the border; max Re λ of one labelled pair changes sign.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from plant.errors import ParameterError
from plant.grid import param_grid
from plant.params import BrakeParams
from plant.sweep import check_criterion, evaluate_grid
from plant.symbolic import SymbolicModel

__all__ = ["Border", "find_borders", "find_path_borders"]


@dataclass(frozen=True)
class Border:
    """Zeros of a criterion along one parameter.

    Attributes
    ----------
    param : str
        Parameter (axis) name.
    criterion : str
        Criterion name.
    crossings : tuple of float
        Parameter values where the criterion changes sign, ascending.
    directions : tuple of str
        Per crossing: ``"stabilising"`` if the criterion turns positive (stable side)
        with increasing parameter, else ``"destabilising"``.
    scan : numpy.ndarray
        Scanned parameter values.
    values : numpy.ndarray
        Criterion on the scan (NaN where no steady state was found).
    """

    param: str
    criterion: str
    crossings: tuple[float, ...]
    directions: tuple[str, ...]
    scan: np.ndarray
    values: np.ndarray

    def as_dict(self) -> dict:
        """JSON-ready dict with ``crossings`` (list of parameter values)."""
        return {
            "param": self.param, "criterion": self.criterion,
            "crossings": [float(c) for c in self.crossings],
            "directions": list(self.directions),
            "range": [float(self.scan[0]), float(self.scan[-1])],
        }


def find_borders(
    model: SymbolicModel,
    params: BrakeParams,
    param: str,
    lo: float,
    hi: float,
    criterion: str = "oscillatory",
    n_scan: int = 201,
    xtol: float = 1e-10,
) -> Border:
    """Find every border of ``criterion`` along ``param`` in [lo, hi].

    Parameters
    ----------
    model : SymbolicModel
        The model.
    params : BrakeParams
        Base parameters.
    param : str
        Parameter field or pseudo axis (``d_rot``, ``cx_ratio``).
    lo, hi : float
        Range (lo < hi, both finite and inside the parameter's allowed range).
    criterion : str
        See :mod:`plant.sweep`.
    n_scan : int
        Scan points for bracketing (a pair of crossings closer than the scan step can be
        missed; raise it for wiggly criteria).
    xtol : float
        Relative tolerance of brentq.

    Raises
    ------
    ParameterError
        Bad range or parameter name.
    ModelError
        Unknown criterion.
    """
    if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
        raise ParameterError(
            f"range of {param!r} must be two finite numbers LO < HI, got [{lo}, {hi}]"
        )
    if n_scan < 3:
        raise ParameterError(f"n_scan must be >= 3, got {n_scan}")
    return find_path_borders(
        model, params, lambda t: {param: t}, lo, hi, criterion, param, n_scan, xtol
    )


def find_path_borders(
    model: SymbolicModel,
    params: BrakeParams,
    path: Callable[[np.ndarray], dict],
    lo: float,
    hi: float,
    criterion: str = "oscillatory",
    name: str = "t",
    n_scan: int = 201,
    xtol: float = 1e-10,
) -> Border:
    """Borders of ``criterion`` along a path t -> {axis: values} through parameter space.

    ``path(t)`` maps an array of path parameters to zipped axis values (e.g. the
    friction fit (2.3) over the speed: {mu_G: mu(v), k_mu: dmu/dv(v), v: v}); the
    crossings are values of t. :func:`find_borders` is the path {param: t}.
    """
    check_criterion(model, criterion)
    if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
        raise ParameterError(
            f"range of {name!r} must be two finite numbers LO < HI, got [{lo}, {hi}]"
        )
    scan = np.linspace(lo, hi, int(n_scan))
    ev = evaluate_grid(model, param_grid(params, path(scan), mesh=False))
    g = np.asarray(ev.value(criterion), dtype=float)

    def scalar(v: float) -> float:
        e = evaluate_grid(model, param_grid(params, path(np.array([v])), mesh=False))
        return float(e.value(criterion)[0])

    crossings, directions = [], []
    for i in range(len(scan) - 1):
        g0, g1 = g[i], g[i + 1]
        if not (np.isfinite(g0) and np.isfinite(g1)):
            continue
        if g0 == 0.0:
            if i == 0 or (np.isfinite(g[i - 1]) and np.sign(g[i - 1]) != np.sign(g1)):
                crossings.append(float(scan[i]))
                directions.append("stabilising" if g1 > 0 else "destabilising")
            continue
        if g0 * g1 < 0:
            root = brentq(scalar, scan[i], scan[i + 1], xtol=xtol * max(1.0, abs(scan[i])),
                          rtol=1e-12)
            crossings.append(float(root))
            directions.append("stabilising" if g1 > 0 else "destabilising")
    return Border(name, criterion, tuple(crossings), tuple(directions), scan, g)
