"""Typed metadata of a :class:`~plant.symbolic.SymbolicModel`, one dataclass per family.

Every model carries a :class:`ModelInfo`: the lever models (single, double, the
four-magnet lever) a :class:`LeverInfo`, the flexible four-magnet frame a
:class:`FrameInfo`. Code that needs a family's data asks for its type
(``isinstance(model.info, FrameInfo)``), so a misspelt key or a missing entry is a type
error, not a silent ``None``. Composition (actuators, sensor outputs) copies the info
with :meth:`ModelInfo.with_`, keeping the family.

This module imports nothing of the model families (their types are annotations only),
so every family can import it without an import cycle.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from plant.errors import ModelError

if TYPE_CHECKING:  # annotations only: no runtime import of the families
    from plant.actuators import PneumaticCylinder, VoltageSupply
    from plant.frame.model import FrameOptions
    from plant.frame.presets import FramePreset
    from plant.frame.reduction import ReducedFrame
    from plant.lever import LeverOptions
    from plant.lever4 import FrameParams
    from plant.operating_point import OperatingPoint
    from plant.symbolic import SymbolicModel

__all__ = [
    "ActuatorSet",
    "FrameInfo",
    "LeverInfo",
    "LocalForm",
    "ModelInfo",
    "SteadyStateHook",
    "frame_info",
    "is_frame",
]

SteadyStateHook = Callable[..., "OperatingPoint"]
"""A family's own steady-state solver ``hook(model, params, u=None, x0=None)``, used by
:func:`plant.operating_point.find_steady_state` instead of its generic Newton."""


@dataclass(frozen=True)
class ActuatorSet:
    """Actuators composed onto a model (:func:`plant.actuation.actuate`).

    Attributes
    ----------
    supply : VoltageSupply or None
        DC converter (None: the ideal source voltage stays an input).
    cylinder : PneumaticCylinder or None
        Pneumatic cylinder (None: ``F_cyl`` stays a parameter).
    kind : str
        ``voltage``, ``pressure`` or ``both``, with ``-individual`` (one cylinder per
        magnet) and ``-per-loop`` (one converter per electrical loop) suffixes.
    """

    supply: VoltageSupply | None
    cylinder: PneumaticCylinder | None
    kind: str


@dataclass(frozen=True, eq=False)
class LocalForm:
    """A model's right-hand side factored through local coordinates.

    ``xdot = B @ y(x, s)`` with ``s = L @ x``: ``s`` are local coordinates (for the
    frame: the position and velocity of every point where a force acts or a gap is
    measured), ``y`` every nonlinear term (for the frame: the local forces, the flux and
    friction-state rates). The Jacobian is then ``B (∂y/∂x + ∂y/∂s L)``, where
    ``∂y/∂x`` and ``∂y/∂s`` are small and sparse (plant/frame/jacobian.py).

    Attributes
    ----------
    x, s : casadi.SX
        States and local-coordinate symbols.
    y : casadi.SX
        The nonlinear terms, in ``x``, ``s``, the inputs and the parameters.
    s_of_x : casadi.SX
        ``L x`` as an expression (substituted for ``s`` after differentiating).
    L, B : numpy.ndarray
        The constant maps.
    """

    x: Any
    s: Any
    y: Any
    s_of_x: Any
    L: np.ndarray
    B: np.ndarray


@dataclass(frozen=True, eq=False)
class ModelInfo:
    """Metadata common to every model family.

    Attributes
    ----------
    design : str
        Passive design variant (:mod:`plant.designs`), ``original`` by default.
    netlist : str
        Name of the coil netlist (:mod:`plant.electrical`), empty if none.
    actuators : ActuatorSet or None
        Composed actuators; None on a base model.
    base_model : str or None
        Name of the base model an actuated model was composed from.
    base_inputs : tuple of str
        Input names of that base model.
    sensors : bool
        Whether the sensor outputs of :func:`plant.sensors.add_sensor_outputs` are there.
    steady_state : SteadyStateHook or None
        The family's own steady-state solver (None: the generic Newton).
    """

    family: ClassVar[str] = "generic"

    design: str = "original"
    netlist: str = ""
    actuators: ActuatorSet | None = None
    base_model: str | None = None
    base_inputs: tuple[str, ...] = ()
    sensors: bool = False
    steady_state: SteadyStateHook | None = None

    def with_(self, **changes: Any) -> ModelInfo:
        """A copy with ``changes`` (same family)."""
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True, eq=False)
class LeverInfo(ModelInfo):
    """Metadata of the lever models (single, double, N-magnet lever; plant/lever.py).

    Attributes
    ----------
    options : LeverOptions or None
        Structural options the model was built with.
    frame : FrameParams or None
        Modal frame parameters of the four-magnet lever model (plant/lever4.py).
    sign_patterns : mapping of str to tuple of int, or None
        Named sign patterns of the frame modes (four-magnet lever), used by the
        symmetry-adapted decomposition (plant/symmetry.py).
    lever_factor, stiffness_factor : float
        Design factors on the lever arm a and on the frame stiffness.
    """

    family: ClassVar[str] = "lever"

    options: LeverOptions | None = None
    frame: FrameParams | None = None
    sign_patterns: Mapping[str, tuple[int, ...]] | None = None
    lever_factor: float = 1.0
    stiffness_factor: float = 1.0


@dataclass(frozen=True, eq=False, kw_only=True)
class FrameInfo(ModelInfo):
    """Metadata of the flexible four-magnet frame model (plant/frame/model.py).

    Attributes
    ----------
    options : FrameOptions
        Build options of the model.
    reduced : ReducedFrame
        The modally reduced frame.
    n_q : int
        Number of modal coordinates (states 0..n_q-1 are q, n_q..2 n_q-1 their rates).
    maps : dict of str to array
        Named point -> 3 × n_q map from the modal coordinates to its x, y, z
        translation.
    frame_preset : FramePreset
        The frame preset (geometry, sections, supports) the model was built from.
    local : LocalForm or None
        The right-hand side factored through the point coordinates (exact structured
        Jacobian); valid for the model it was built with (its states ``x``), not for a
        composition with more states.
    """

    family: ClassVar[str] = "frame"

    options: FrameOptions
    reduced: ReducedFrame
    n_q: int
    maps: Mapping[str, np.ndarray]
    frame_preset: FramePreset
    local: LocalForm | None = None


def is_frame(model: SymbolicModel) -> bool:
    """Whether ``model`` (base, actuated or with sensors) is of the frame family."""
    return isinstance(model.info, FrameInfo)



def frame_info(model: SymbolicModel) -> FrameInfo:
    """The :class:`FrameInfo` of a frame-family ``model``.

    Raises
    ------
    ModelError
        If ``model`` is not of the frame family.
    """
    if not isinstance(model.info, FrameInfo):
        raise ModelError(f"model {model.name!r} is not the flexible frame model "
                         f"(family {model.info.family!r})")
    return model.info

