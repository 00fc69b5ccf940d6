"""Parameter grids: a packed parameter matrix over axes of parameter values.

:func:`param_grid` packs a parameter matrix from a base :class:`~plant.params.BrakeParams`
and axes ``{name: values}`` (a full tensor grid, or zipped point by point); the derived
defaults (c_x, d_x when the user did not set them) are recomputed per point with the
functions of :mod:`plant.derived`, so they follow C_rot, D, a ... exactly as
:meth:`BrakeParams.c_x_eff` does. Besides the parameter fields, the pseudo axes of
:data:`PSEUDO_AXES` (``d_rot``, ``cx_ratio``) are accepted. :func:`params_at` gives back
the :class:`~plant.params.BrakeParams` of one point.

The grids feed the batched linearisation (:func:`plant.batch.batch_linearize`) and through
it stability maps, borders, root loci and the sign-pattern maps.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from plant import derived
from plant.errors import ParameterError
from plant.params import FIELD_SPECS, BrakeParams
from plant.symbolic import PARAM_NAMES, pack_params

__all__ = ["PSEUDO_AXES", "ParamGrid", "param_grid", "params_at"]

PSEUDO_AXES: dict[str, str] = {
    "d_rot": "rotational damping d_rot (N m s/rad); sets D through the damping convention",
    "cx_ratio": "ratio 2 c_x b^2 / c_rot of the double model (-); sets c_x",
}
"""Axes that are not parameter fields but set one (derived quantities)."""

_INDEX = {name: i for i, name in enumerate(PARAM_NAMES)}


@dataclass(frozen=True)
class ParamGrid:
    """A packed parameter matrix over a grid of axes.

    Attributes
    ----------
    P : numpy.ndarray
        Parameter matrix, shape (len(PARAM_NAMES), n_points); column k is the packed
        vector of point k.
    U : numpy.ndarray
        Input matrix, shape (1, n_points) (source voltage, V).
    axes : dict of str to numpy.ndarray
        The axis values, in the order given.
    shape : tuple of int
        Grid shape (one entry per axis, ``indexing="ij"``).
    base : BrakeParams
        The base parameter set.
    """

    P: np.ndarray
    U: np.ndarray
    axes: dict[str, np.ndarray]
    shape: tuple[int, ...]
    base: BrakeParams

    @property
    def n_points(self) -> int:
        """Number of grid points."""
        return int(self.P.shape[1])

    def column(self, name: str) -> np.ndarray:
        """Values of the packed parameter ``name`` at every point."""
        return self.P[_INDEX[name]]


def _check_axis(name: str, values: np.ndarray) -> None:
    if values.ndim != 1 or values.size == 0:
        raise ParameterError(f"axis {name!r} needs a non-empty 1-D list of values")
    if not np.all(np.isfinite(values)):
        raise ParameterError(f"axis {name!r} has non-finite values")
    if name in PSEUDO_AXES:
        if np.any(values < 0) or (name == "cx_ratio" and np.any(values <= 0)):
            raise ParameterError(
                f"axis {name!r} values must be {'positive' if name == 'cx_ratio' else '>= 0'}"
                f"; got min {values.min():g}"
            )
        return
    spec = FIELD_SPECS[name]
    bad = (values < spec.lower) | (values > spec.upper)
    if spec.lower_open:
        bad |= values == spec.lower
    if np.any(bad):
        v = values[bad][0]
        raise ParameterError(
            f"axis {name!r}: value {v:g} {spec.unit} is outside its allowed range "
            f"{spec.range_text()} ({spec.doc})"
        )


def _valid_axes_text() -> str:
    names = [n for n in FIELD_SPECS]
    return ", ".join([*names, *PSEUDO_AXES])


def param_grid(
    params: BrakeParams,
    axes: Mapping[str, Sequence[float] | np.ndarray],
    mesh: bool = True,
) -> ParamGrid:
    """Pack a parameter matrix for ``params`` with the given axes varied.

    Parameters
    ----------
    params : BrakeParams
        Base parameter set.
    axes : mapping of str to array_like
        Axis name -> values. Names are numeric parameter fields or :data:`PSEUDO_AXES`.
    mesh : bool
        True: full tensor grid (``indexing="ij"``); False: all axes have the same length
        and are zipped point by point.

    Returns
    -------
    ParamGrid

    Raises
    ------
    ParameterError
        Unknown axis names (the message lists the valid ones), bad values, unequal
        lengths with ``mesh=False``.
    """
    vals = {}
    for name, v in axes.items():
        if name not in FIELD_SPECS and name not in PSEUDO_AXES:
            raise ParameterError(
                f"unknown axis {name!r}; valid axes are: {_valid_axes_text()}"
            )
        arr = np.atleast_1d(np.asarray(v, dtype=float))
        _check_axis(name, arr)
        vals[name] = arr
    if mesh:
        grids = np.meshgrid(*vals.values(), indexing="ij") if vals else []
        shape = tuple(len(v) for v in vals.values())
        cols = {n: g.ravel() for n, g in zip(vals, grids)}
    else:
        lengths = {len(v) for v in vals.values()}
        if len(lengths) > 1:
            raise ParameterError(f"zipped axes need equal lengths, got {sorted(lengths)}")
        cols = dict(vals)
        shape = (lengths.pop() if lengths else 1,)
    n = math.prod(shape) if shape else 1
    p0 = pack_params(params)
    P = np.repeat(p0[:, None], n, axis=1)
    for name, col in cols.items():
        if name in _INDEX:
            P[_INDEX[name]] = col
    conv = params.damping_convention

    def get(name):
        return P[_INDEX[name]]

    I = derived.inertia(get("m_MG"), get("a"))
    c_rot = derived.rotational_stiffness(get("C_rot"), get("c_rot0"))
    if "d_rot" in cols:
        if "D" in cols:
            raise ParameterError("axes 'd_rot' and 'D' both set the damping; choose one")
        unit = derived.rotational_damping(1.0, c_rot, I, conv)
        P[_INDEX["D"]] = cols["d_rot"] / unit
    d_rot = derived.rotational_damping(get("D"), c_rot, I, conv)
    b = get("b")
    if "cx_ratio" in cols:
        if "c_x" in cols:
            raise ParameterError("axes 'cx_ratio' and 'c_x' both set c_x; choose one")
        P[_INDEX["c_x"]] = cols["cx_ratio"] * c_rot / (2.0 * b**2)
    elif params.c_x is None and "c_x" not in cols:
        P[_INDEX["c_x"]] = derived.lateral_stiffness(None, c_rot, b)
    if params.d_x is None and "d_x" not in cols:
        P[_INDEX["d_x"]] = derived.lateral_stiffness(None, d_rot, b)
    U = np.full((1, n), float(params.u_src))
    if "u_src" in cols:
        U[0] = cols["u_src"]
    return ParamGrid(P=P, U=U, axes=vals, shape=shape, base=params)


def params_at(grid: ParamGrid, k: int) -> BrakeParams:
    """The :class:`BrakeParams` of point ``k`` of ``grid`` (for per-point fallbacks).

    Fields that the grid varies are set; c_x, d_x stay ``None`` (derived) unless an axis
    sets them, so the result packs to the same column.
    """
    changes: dict[str, float] = {}
    for name in grid.axes:
        if name == "d_rot":
            changes["D"] = float(grid.column("D")[k])
        elif name == "cx_ratio":
            changes["c_x"] = float(grid.column("c_x")[k])
        else:
            changes[name] = float(grid.P[_INDEX[name], k])
    return grid.base.replace(**changes)
