"""Gain scheduling over the vehicle speed along the friction characteristic mu(v).

At each speed v_k of a grid the plant is linearised with the friction of the fit (2.3)
at that speed (the fit law follows v by itself; with the linear law mu_G and k_mu are
set from the fit at v_k, as ``--mu-level`` does in mtbctl/common.py), and a discrete LQR
is designed there (controllers/lqr.py, same weight rule). The controller measures the
states and the vehicle speed ``v_vcl`` and applies

.. math:: u = u_{op}(v) - K(v) (x - x_{op}(v))

with K, x_op, u_op interpolated linearly in v between grid points and held constant
outside the grid. Bumpless: the law is a continuous function of (v, x), so the command
never jumps when v crosses a grid point; at the design speeds it equals the local LQR.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from controllers.errors import DesignError
from controllers.linear_plant import LinearPlant, as_array, linear_plant
from controllers.lqr import design_lqr
from plant.friction import mu_fit, mu_fit_slope
from plant.model_info import is_frame
from plant.params import BrakeParams
from plant.progress import ProgressFn, tracked
from plant.symbolic import SymbolicModel
from plant.units import kmh_to_ms

__all__ = ["V_EPS_FIT", "ScheduledController", "design_scheduled", "grid_weights",
           "params_at_speed", "plants_along_speed"]


def params_at_speed(params: BrakeParams, v: float, mu_level: str | None = None) -> BrakeParams:
    """Parameters at speed ``v`` (m/s) on the friction characteristic ``mu_level``."""
    level = mu_level or params.mu_level
    if params.friction_law == "linear":
        return params.replace(v=float(v), mu_level=level, mu_G=float(mu_fit(v, level)),
                              k_mu=float(mu_fit_slope(v, level)))
    return params.replace(v=float(v), mu_level=level)


#: Smallest |v| regularisation (m/s) of the fit law in linearisations along mu(v): the
#: fit's slope is singular at standstill (docs/model_notes.md).
V_EPS_FIT = 0.05


def plants_along_speed(model: SymbolicModel, params: BrakeParams,
                       speeds_kmh: Iterable[float], mu_level: str | None = None, *,
                       v_eps_floor: float = V_EPS_FIT,
                       meta: Mapping[str, Any] | None = None
                       ) -> Iterator[tuple[float, LinearPlant]]:
    """Linearise ``model`` at each speed on the friction characteristic ``mu_level``.

    The friction follows mu(v) (:func:`params_at_speed`), the fit law gets
    v_eps >= ``v_eps_floor`` (default :data:`V_EPS_FIT`; 0 keeps the parameters' own),
    ``meta`` goes to :func:`controllers.linear_plant.linear_plant`, and on the frame
    (several contact steady states) the steady state is continued from the previous
    speed, so give the speeds in the order
    the branch is to be followed (lowest first: friction selects the outward-endpiece
    branch there).

    Yields
    ------
    (float, LinearPlant)
        The speed (km/h) and the plant linearised there.
    """
    frame = is_frame(model)
    x_prev = None
    for vk in speeds_kmh:
        pk = params_at_speed(params, kmh_to_ms(vk), mu_level)
        if pk.friction_law == "fit" and pk.v_eps < v_eps_floor:
            pk = pk.replace(v_eps=v_eps_floor)
        lp = linear_plant(model, pk, x0=x_prev, meta=meta)
        if frame:
            x_prev = lp.op.x
        yield float(vk), lp


def grid_weights(grid: np.ndarray, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Linear interpolation on an increasing grid, held constant beyond its ends.

    Parameters
    ----------
    grid : array (n,)
        Increasing grid values.
    x : float or array
        Where to interpolate (the grid's unit).

    Returns
    -------
    j0, j1, w : arrays of x's shape
        Neighbour indices and weight: the value at ``x`` is ``(1 - w) f[j0] + w f[j1]``
        (exactly ``f`` at the grid points and beyond the ends; ``j0 = j1 = 0`` for a
        one-point grid).
    """
    g = np.asarray(grid, dtype=float)
    xc = np.clip(np.asarray(x, dtype=float), g[0], g[-1])
    if g.size == 1:
        zero = np.zeros(xc.shape, dtype=int)
        return zero, zero, np.zeros(xc.shape)
    j0 = np.clip(np.searchsorted(g, xc) - 1, 0, g.size - 2)
    j1 = j0 + 1
    return j0, j1, (xc - g[j0]) / (g[j1] - g[j0])


class ScheduledController:
    """State feedback with gains and operating point interpolated in the speed.

    Parameters
    ----------
    v_grid : array (n_v,)
        Increasing design speeds (m/s).
    K : array (n_v x n_c x n_x)
        Gains at the grid speeds.
    x_op : array (n_v x n_x)
        Operating-point states.
    u_op : array (n_v x n_u)
        Operating-point inputs.
    controlled : sequence of int
        Controlled input indices.
    state_names : sequence of str
        Measured states; the measurement vector is the states followed by ``v_vcl``.
    input_names : sequence of str
        All input names.
    sample_time : float or None
        Sample time (s).
    """

    kind = "scheduled"

    def __init__(self, v_grid, K, x_op, u_op, controlled, state_names, input_names,
                 sample_time: float | None = 1e-3, name: str = "scheduled",
                 design: Mapping[str, Any] | None = None) -> None:
        self.v_grid = np.asarray(v_grid, dtype=float).ravel()
        n_v = self.v_grid.size
        if n_v < 1 or np.any(np.diff(self.v_grid) <= 0):
            raise DesignError("the speed grid must be non-empty and strictly increasing")
        self.state_names = tuple(state_names)
        self.input_names = tuple(input_names)
        self.controlled = tuple(int(i) for i in controlled)
        n_x, n_c, n_u = len(self.state_names), len(self.controlled), len(self.input_names)
        self.K = as_array(K, (n_v, n_c, n_x), "K")
        self.x_op = as_array(x_op, (n_v, n_x), "x_op")
        self.u_op = as_array(u_op, (n_v, n_u), "u_op")
        self.measurements = (*self.state_names, "v_vcl")
        self.schedule_measurements = ("v_vcl",)
        self.sample_time = None if sample_time is None else float(sample_time)
        self.name = name
        self.design_info = dict(design or {})

    @classmethod
    def design(cls, plant: LinearPlant, inputs="voltage", **kw) -> ScheduledController:
        """Scheduled LQR for ``plant``'s model and parameters (see
        :func:`design_scheduled`; the plant's speed is replaced by the grid)."""
        return design_scheduled(plant.model, plant.params, inputs=inputs,
                                meta=plant.meta, **kw)

    def reset(self) -> None:
        """Static law: nothing to reset."""

    def gains_at(self, v: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Interpolated (K, x_op, u_op) at speed ``v`` (m/s)."""
        j0, j1, w = grid_weights(self.v_grid, float(v))
        return (
            (1 - w) * self.K[j0] + w * self.K[j1],
            (1 - w) * self.x_op[j0] + w * self.x_op[j1],
            (1 - w) * self.u_op[j0] + w * self.u_op[j1],
        )

    def measurement_op(self, y: np.ndarray) -> np.ndarray:
        """Operating-point measurements at the speed of ``y`` (its last entry, m/s):
        the interpolated states followed by that speed (for a washout,
        controllers/washout.py)."""
        v = float(np.asarray(y, dtype=float)[-1])
        _, x_op, _ = self.gains_at(v)
        return np.append(x_op, v)

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """Absolute input for measured states + speed ``y``."""
        y = np.asarray(y, dtype=float)
        K, x_op, u_op = self.gains_at(y[-1])
        u = u_op.copy()
        u[list(self.controlled)] -= K @ (y[:-1] - x_op)
        return u

    def to_dict(self) -> dict[str, Any]:
        """Exact numeric content."""
        return {"kind": self.kind, "name": self.name, "v_grid": self.v_grid.tolist(),
                "K": self.K.tolist(), "x_op": self.x_op.tolist(), "u_op": self.u_op.tolist(),
                "controlled": list(self.controlled), "state_names": list(self.state_names),
                "input_names": list(self.input_names), "sample_time": self.sample_time}

    @classmethod
    def from_dict(cls, d, design=None):
        """Rebuild from :meth:`to_dict` output."""
        return cls(d["v_grid"], d["K"], d["x_op"], d["u_op"], d["controlled"],
                   d["state_names"], d["input_names"], d["sample_time"], d["name"], design)


def design_scheduled(
    model: SymbolicModel,
    params: BrakeParams,
    v_grid_kmh: Sequence[float] = (3, 5, 10, 15, 20, 25, 30, 40, 50, 60, 70),
    inputs: str | Sequence[str] = "voltage",
    *,
    mu_level: str | None = None,
    sample_time: float | None = 1e-3,
    rel: float = 10.0,
    name: str | None = None,
    meta: Mapping[str, Any] | None = None,
    progress: ProgressFn | None = None,
) -> ScheduledController:
    """LQR designs on a speed grid along mu(v), interpolated (see module docstring).

    Parameters
    ----------
    model : SymbolicModel
        Actuated model (plant/actuators.py, with sensor outputs).
    params : BrakeParams
        Parameters; ``v`` and friction are replaced per grid speed.
    v_grid_kmh : sequence of float
        Design speeds (km/h), increasing.
    inputs : str or sequence of str
        Controlled inputs (voltage, pressure, both or names).
    mu_level : {"high", "mean", "low"}, optional
        Friction characteristic (default ``params.mu_level``).
    sample_time : float or None
        Sample time (s) of the discrete designs.
    rel : float
        Bryson factor (controllers/lqr.py).
    progress : callable, optional
        ``progress(done, total, label)`` after each design speed (plant/progress.py).
    """
    grid = np.asarray(v_grid_kmh, dtype=float)
    if grid.size < 1 or np.any(np.diff(grid) <= 0) or grid[0] <= 0:
        raise DesignError(f"speed grid {grid.tolist()} km/h must be positive and increasing")
    Ks, xs, us, eigs = [], [], [], []
    plants: list[LinearPlant] = []
    controlled: tuple[int, ...] = ()
    # the designs keep the parameters' own v_eps (no floor); on the frame the steady
    # state is continued along the speeds
    speeds = tracked(grid, progress, grid.size, "{item:g} km/h")
    for _, lp in plants_along_speed(model, params, speeds, mu_level, v_eps_floor=0.0,
                                    meta=meta):
        c = design_lqr(lp, inputs, sample_time=sample_time, rel=rel, margins=False)
        controlled = c.controlled
        plants.append(lp)
        Ks.append(c.K)
        xs.append(lp.op.x)
        us.append(lp.op.u)
        eigs.append(c.design_info["closed_loop_eigenvalues"])
    inputs_used = [model.input_names[i] for i in controlled]
    design = {
        "type": "scheduled",
        "discrete": sample_time is not None,
        "controlled_inputs": inputs_used,
        "schedule_variable": "v_vcl",
        "v_grid_kmh": grid,
        "mu_level": mu_level or params.mu_level,
        "weights": "bryson",
        "bryson_rel": rel,
        "closed_loop_eigenvalues": eigs[int(np.argmax([e.real.max() for e in eigs]))],
        "closed_loop_max_re_per_speed": [float(e.real.max()) for e in eigs],
        "open_loop_max_re_per_speed": [
            float(np.linalg.eigvals(np.asarray(p.sys.A)).real.max()) for p in plants
        ],
        "plant": plants[0].meta,
        "units": plants[0].signal_units(),
    }
    return ScheduledController(
        kmh_to_ms(grid), np.array(Ks), np.array(xs), np.array(us), controlled,
        model.state_names, model.input_names, sample_time,
        name or f"scheduled-{inputs if isinstance(inputs, str) else '+'.join(inputs_used)}",
        design,
    )
