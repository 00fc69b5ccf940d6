"""Registry of study analyses, controllers and scenarios, and the per-point context.

An analysis maps a :class:`PointContext` (model name, design, parameter set, the point's
grid values and seed) and its options to a flat ``dict`` of floats and small arrays
(plain numpy / lists: results cross process and network boundaries, and a
``control.StateSpace`` does not pickle). Keys are prefixed with the analysis name
(``eig.max_re``, ``steady_state.F_B``).

The analysis modules (:mod:`mtbctl.study.analyses`, :mod:`mtbctl.study.closed_loop`,
:mod:`mtbctl.study.timedomain`) register into this module; :mod:`mtbctl.study.catalogue`
imports them all, so the registry is complete wherever the catalogue is imported.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from plant.errors import ModelError, ParameterError, SteadyStateError, unknown_choice
from plant.limit_cycle import LimitCycleError
from plant.linearize import LinearMatrices, linear_matrices
from plant.models import get_model
from plant.operating_point import OperatingPoint, find_steady_state
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel

__all__ = [
    "ANALYSES",
    "CONTROLLERS",
    "PLANT_ERRORS",
    "SCENARIOS",
    "Analysis",
    "Outputs",
    "PointContext",
    "analysis_by_name",
    "register_analysis",
    "register_controller",
    "register_scenario",
]

Outputs = dict[str, Any]
"""Flat analysis result: ``name -> float`` or ``name -> list`` (small arrays)."""

PLANT_ERRORS: tuple[type[Exception], ...] = (
    SteadyStateError, LimitCycleError, ModelError, ParameterError, np.linalg.LinAlgError,
    ArithmeticError)
"""Errors that make one point fail (stored with the reason) instead of the whole run."""


@dataclass
class PointContext:
    """Everything an analysis may use about one study point.

    The model, the steady state and the linear matrices are computed on first use and
    shared by all analyses of the point (``eig`` reuses the steady state of
    ``steady_state``).

    Attributes
    ----------
    point_id : int
        Id of the point in the study (row-major order of the grid product).
    model_name, design : str
        Model and passive design variant.
    params : BrakeParams
        Full parameter set of the point.
    axes : dict
        The point's grid values (``{"C_rot": 1.2, "speed_kmh": 20.0}``).
    seed : int
        Seed of the point, derived from the study seed and ``point_id``.
    controller : str
        Controller name (``passive``: none).
    scenario : str or None
        Scenario name for time-domain analyses.
    """

    point_id: int
    model_name: str
    design: str
    params: BrakeParams
    axes: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    controller: str = "passive"
    scenario: str | None = None

    @cached_property
    def model(self) -> SymbolicModel:
        """The symbolic model (cached per process by the model registry)."""
        return get_model(self.model_name, self.params, self.design)

    @cached_property
    def operating_point(self) -> OperatingPoint:
        """Steady state at the point's parameters (raises SteadyStateError)."""
        return find_steady_state(self.model, self.params)

    @cached_property
    def matrices(self) -> LinearMatrices:
        """Exact linearisation (A, B, C, D) at the steady state."""
        return linear_matrices(self.model, self.operating_point)

    @cached_property
    def A(self) -> np.ndarray:
        """System matrix at the steady state (prefilled by the batch path if it ran)."""
        return self.matrices.A

    def rng(self) -> np.random.Generator:
        """A random generator seeded with the point's seed."""
        return np.random.default_rng(self.seed)



PointFunc = Callable[[PointContext, Mapping[str, Any]], Outputs]
BatchFunc = Callable[[Sequence[PointContext], Mapping[str, Any]], list[Outputs | Exception]]


@dataclass(frozen=True)
class Analysis:
    """A registered analysis.

    Attributes
    ----------
    name : str
        Name used in study files and as the key prefix of its outputs.
    func : callable
        ``(ctx, options) -> flat dict`` for one point.
    description : str
        One line for ``mtbctl study analyses`` and error messages.
    options : dict
        Option names with their defaults (a study file may set only these).
    needs : frozenset of str
        ``"scenario"``: the study must list scenarios (time-domain analyses);
        ``"steady_state"``: uses the steady state / system matrix, so the chunk runner
        computes them for the whole chunk at once first (:func:`prefill_steady_states`);
        ``"closed_loop"``: runs the point's controller (the others describe the passive
        brake, so a study pairing them with a controller other than ``passive`` is
        refused).
    batch : callable, optional
        ``(contexts, options) -> list of flat dicts`` for a whole chunk (vectorised); an
        exception instance in place of a dict marks that point as failed.
    check : callable, optional
        ``(model, options) -> error text or None``, run once per model when the study
        file is validated (e.g. unknown output names).
    """

    name: str
    func: PointFunc
    description: str
    options: Mapping[str, Any] = field(default_factory=dict)
    needs: frozenset[str] = frozenset()
    batch: BatchFunc | None = None
    check: Callable[[SymbolicModel, Mapping[str, Any]], str | None] | None = None

    def option_lower(self, key: str) -> tuple[float, bool]:
        """Lower bound ``(value, open)`` of a numeric option: every numeric option is a
        time, step, speed or count, so it must be finite and >= 0, and > 0 if its
        default is > 0 (``t_end``, ``dt_out``, ``sample_time``)."""
        default = self.options.get(key)
        return 0.0, isinstance(default, int | float) and default > 0

    def run_chunk(self, contexts: Sequence[PointContext],
                  options: Mapping[str, Any]) -> list[Outputs | Exception]:
        """Evaluate the analysis on every context (batch path if there is one)."""
        if self.batch is not None:
            return self.batch(contexts, options)
        return [self.func(ctx, options) for ctx in contexts]


ANALYSES: dict[str, Analysis] = {}
"""Registered analyses by name."""


def register_analysis(
    name: str,
    func: PointFunc,
    description: str,
    options: Mapping[str, Any] | None = None,
    needs: Sequence[str] = (),
    batch: BatchFunc | None = None,
    check: Callable[[SymbolicModel, Mapping[str, Any]], str | None] | None = None,
) -> Analysis:
    """Register (or replace) an analysis and return it (fields as in :class:`Analysis`)."""
    analysis = Analysis(name, func, description, dict(options or {}), frozenset(needs), batch,
                        check)
    ANALYSES[name] = analysis
    return analysis


def analysis_by_name(name: str) -> Analysis:
    """Return the named analysis; KeyError lists the registered ones."""
    try:
        return ANALYSES[name]
    except KeyError:
        raise unknown_choice("analysis", name, ANALYSES, error=KeyError) from None


CONTROLLERS: dict[str, str] = {"passive": "no controller (the passive brake)"}
"""Controller names a study may list, with a description. Controller-aware analyses
(``braking``) build the controller from the name through the controllers package."""

SCENARIOS: dict[str, str] = {}
"""Scenario names a study may list (braking manoeuvres), with a description."""


def register_controller(name: str, description: str) -> None:
    """Make ``name`` a valid controller in study files."""
    CONTROLLERS[name] = description


def register_scenario(name: str, description: str) -> None:
    """Make ``name`` a valid scenario in study files."""
    SCENARIOS[name] = description
