"""The symbolic model object every analysis, simulation and environment derives from.

A :class:`SymbolicModel` is the one definition of a system (README): casadi SX
states ``x``, inputs ``u`` and parameters ``p``, the right-hand side ``xdot = f(x, u, p)``
and named outputs ``y = h(x, u, p)``. Compiled casadi functions (right-hand side, exact
AD Jacobians, outputs) are built once per model and cached on it.

The numeric parameter vector ``p`` is packed from a :class:`~plant.params.BrakeParams`
by :func:`pack_params`; its order is :data:`PARAM_NAMES`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property, wraps
from typing import TypeVar

import casadi as ca
import numpy as np

from plant.friction import MU_FIT_LEVELS
from plant.model_info import ModelInfo
from plant.params import CORE_FIELDS, FRAME_FIELDS, BrakeParams

__all__ = [
    "PARAM_NAMES",
    "SymbolicModel",
    "pack_params",
    "param_symbols",
]

PARAM_NAMES: tuple[str, ...] = (*CORE_FIELDS, "mu_k_level", *FRAME_FIELDS)
"""Order of the numeric parameter vector: every numeric field of the lever models (c_x
and d_x hold their effective values), the level factor of the friction fit (2.3), then
the four-magnet frame fields (:data:`plant.params.FRAME_FIELDS`)."""


def param_symbols() -> tuple[ca.SX, dict[str, ca.SX]]:
    """Return the symbolic parameter vector and a name -> element mapping."""
    p = ca.SX.sym("p", len(PARAM_NAMES))
    return p, {name: p[i] for i, name in enumerate(PARAM_NAMES)}


def pack_params(params: BrakeParams) -> np.ndarray:
    """Pack ``params`` into the numeric vector ordered as :data:`PARAM_NAMES`."""
    values = []
    for name in PARAM_NAMES:
        if name == "c_x":
            values.append(params.c_x_eff)
        elif name == "d_x":
            values.append(params.d_x_eff)
        elif name == "mu_k_level":
            values.append(MU_FIT_LEVELS[params.mu_level].k_level)
        else:
            values.append(float(getattr(params, name)))
    return np.asarray(values, dtype=float)


@dataclass(eq=False)
class SymbolicModel:
    """A system written once in casadi SX, with names and units.

    Attributes
    ----------
    name : str
        Model name (``single``, ``double-series`` ...).
    x, u, p : casadi.SX
        State, input and parameter column vectors.
    xdot : casadi.SX
        Right-hand side f(x, u, p).
    outputs : dict of str to casadi.SX
        Named scalar outputs h(x, u, p), in the order they are reported.
    state_names, input_names : tuple of str
        Names of the states and inputs.
    units : dict of str to str
        SI unit of each state, input and output.
    guess : casadi.SX
        Initial guess of the steady state as a function of ``u`` and ``p``.
    magnet_states : tuple of tuple of int
        For each magnet, the indices of its states in the same order for every magnet
        (e.g. alpha, omega, phi); used by symmetry-adapted mode labelling.
    magnet_names : tuple of str
        Names of the magnets (``A``, ``B`` ...), empty suffix for the single model.
    info : ModelInfo
        Typed build options and metadata of the model's family (plant/model_info.py:
        :class:`~plant.model_info.LeverInfo`, :class:`~plant.model_info.FrameInfo`).
    """

    name: str
    x: ca.SX
    u: ca.SX
    p: ca.SX
    xdot: ca.SX
    outputs: dict[str, ca.SX]
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    units: dict[str, str]
    guess: ca.SX
    magnet_states: tuple[tuple[int, ...], ...] = ()
    magnet_names: tuple[str, ...] = ()
    info: ModelInfo = field(default_factory=ModelInfo)

    # --- sizes and names --------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Number of states."""
        return int(self.x.numel())

    @property
    def n_inputs(self) -> int:
        """Number of inputs."""
        return int(self.u.numel())

    @property
    def output_names(self) -> tuple[str, ...]:
        """Names of the outputs, in order."""
        return tuple(self.outputs)

    def output_index(self, names: Sequence[str]) -> list[int]:
        """Indices of the named outputs; raises KeyError naming the valid ones."""
        index = {n: i for i, n in enumerate(self.outputs)}
        missing = [n for n in names if n not in index]
        if missing:
            raise KeyError(
                f"unknown output(s) {missing} of model {self.name!r}; "
                f"available: {', '.join(self.outputs)}"
            )
        return [index[n] for n in names]

    @cached_property
    def used_params(self) -> frozenset[str]:
        """Names of the packed parameters (:data:`PARAM_NAMES`) that the right-hand side
        or an output depends on; a change of any other entry has no effect on the model
        (e.g. ``C_rot`` of the four-magnet lever, whose frame comes from its modal
        frequencies, or ``mu_G`` under the friction fit)."""
        sp = ca.jacobian_sparsity(ca.vertcat(self.xdot, self.y), self.p)
        cols = set(np.asarray(sp.get_col(), dtype=int).tolist())
        return frozenset(n for i, n in enumerate(PARAM_NAMES) if i in cols)

    # --- compiled functions -------------------------------------------------------------
    @cached_property
    def y(self) -> ca.SX:
        """All outputs stacked into one column."""
        return ca.vertcat(*self.outputs.values())

    @cached_property
    def f(self) -> ca.Function:
        """Right-hand side ``f(x, u, p) -> xdot``."""
        return ca.Function("f", [self.x, self.u, self.p], [self.xdot], ["x", "u", "p"], ["xdot"])

    @cached_property
    def jacobians(self) -> ca.Function:
        """Exact AD Jacobians ``(x, u, p) -> (A, B, C, D)`` of f and h."""
        A = ca.jacobian(self.xdot, self.x)
        B = ca.jacobian(self.xdot, self.u)
        C = ca.jacobian(self.y, self.x)
        D = ca.jacobian(self.y, self.u)
        return ca.Function(
            "jacobians", [self.x, self.u, self.p], [A, B, C, D],
            ["x", "u", "p"], ["A", "B", "C", "D"],
        )

    @cached_property
    def h(self) -> ca.Function:
        """Outputs ``h(x, u, p) -> y``."""
        return ca.Function("h", [self.x, self.u, self.p], [self.y], ["x", "u", "p"], ["y"])

    @cached_property
    def f_and_dfdx(self) -> ca.Function:
        """``(x, u, p) -> (xdot, df/dx)`` for implicit integrators and Newton steps."""
        return ca.Function(
            "f_dfdx", [self.x, self.u, self.p],
            [self.xdot, ca.jacobian(self.xdot, self.x)],
        )

    @cached_property
    def guess_fn(self) -> ca.Function:
        """Steady-state initial guess ``(u, p) -> x0``."""
        return ca.Function("guess", [self.u, self.p], [self.guess])

    def output_fn(self, names: Sequence[str]) -> ca.Function:
        """Function ``(x, u, p) -> selected outputs`` for the named outputs."""
        idx = self.output_index(names)
        return ca.Function(
            "h_sel", [self.x, self.u, self.p], [ca.vertcat(*[self.y[i] for i in idx])]
        )

    # --- numeric helpers ----------------------------------------------------------------
    def rhs(self, x, u, p) -> np.ndarray:
        """Evaluate the right-hand side numerically (1-D arrays in, 1-D array out)."""
        return np.asarray(self.f(x, u, p)).ravel()

    def output_values(self, x, u, p) -> dict[str, float]:
        """Evaluate all outputs numerically as a name -> value dict."""
        y = np.asarray(self.h(x, u, p)).ravel()
        return dict(zip(self.outputs, y.tolist(), strict=True))

    def symbols(self, names: Mapping[str, int] | None = None) -> dict[str, ca.SX]:
        """Return the state symbols by name."""
        return {n: self.x[i] for i, n in enumerate(self.state_names)}


_T = TypeVar("_T")


def per_model(build: Callable[[SymbolicModel], _T]) -> Callable[[SymbolicModel], _T]:
    """Cache ``build(model)`` per model object for the life of the process.

    Keyed by ``id(model)`` and checked by identity, so a new model that reuses a freed
    id gets its own value; the cache keeps the models it has seen alive. The store is the
    wrapper's ``cache`` attribute (tests replace it to start empty).
    """

    @wraps(build)
    def cached(model: SymbolicModel) -> _T:
        store: dict[int, tuple[SymbolicModel, _T]] = cached.cache  # type: ignore[attr-defined]
        hit = store.get(id(model))
        if hit is None or hit[0] is not model:
            hit = (model, build(model))
            store[id(model)] = hit
        return hit[1]

    cached.cache = {}  # type: ignore[attr-defined]
    return cached
