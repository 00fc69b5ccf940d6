"""Registry of the systems: model name -> symbolic model for a parameter set.

``get_model(name, params)`` returns the (cached) :class:`~plant.symbolic.SymbolicModel`
whose structure fits ``params`` (damping convention, friction law ...). Other model
families register themselves with :func:`register_model`.
"""

from __future__ import annotations

from collections.abc import Callable

from plant.errors import ModelError, unknown_choice
from plant.lever import LeverOptions, cached_lever_model
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel

__all__ = ["MODEL_NAMES", "get_model", "lever_options", "register_model"]

ModelBuilder = Callable[[BrakeParams, str], SymbolicModel]
"""Builds a model for a parameter set and a design name (see :mod:`plant.designs`)."""

_REGISTRY: dict[str, ModelBuilder] = {}


def lever_options(params: BrakeParams, lateral_friction: bool | None = None) -> LeverOptions:
    """Structural options of a lever model taken from ``params``.

    Lateral friction is included when ``kappa > 0`` unless ``lateral_friction`` says
    otherwise.
    """
    if lateral_friction is None:
        lateral_friction = params.kappa > 0.0
    return LeverOptions(
        damping_convention=params.damping_convention,
        friction_law=params.friction_law,
        mu_level=params.mu_level,
        lateral_friction=lateral_friction,
        mu_table=params.friction_table(),
    )


def register_model(name: str, builder: ModelBuilder) -> None:
    """Register a model family under ``name``."""
    _REGISTRY[name] = builder


def _chapter3(name: str) -> ModelBuilder:
    def build(params: BrakeParams, design: str) -> SymbolicModel:
        if design != "original":
            raise ModelError(
                f"model {name!r} has no design variants (got --design {design!r}); change "
                "its parameters instead (e.g. --set C_rot=1.2, --set a=0.1)"
            )
        return cached_lever_model(name, lever_options(params))

    return build


for _name in ("single", "double-series", "double-parallel"):
    register_model(_name, _chapter3(_name))


def _four_magnet_lever(sym_shape: str) -> ModelBuilder:
    def build(params: BrakeParams, design: str) -> SymbolicModel:
        from plant.lever4 import FrameParams, four_magnet_lever_model

        return four_magnet_lever_model(params, design, FrameParams(sym_shape=sym_shape))

    return build


# The reduced four-magnet lever model (plant.lever4); the -counterphase variant has the
# 1st symmetric mode (+,-,+,-) instead of (+,+,+,+).
register_model("four-magnet-lever", _four_magnet_lever("inphase"))
register_model("four-magnet-lever-counterphase", _four_magnet_lever("counterphase"))


def _four_magnet(params: BrakeParams, design: str) -> SymbolicModel:
    from plant.frame.model import frame_model  # lazy: the frame sub-package is large

    return frame_model(design, params)


register_model("four-magnet", _four_magnet)

MODEL_NAMES = _REGISTRY.keys()
"""Names of the registered models (a live view)."""


def get_model(
    name: str, params: BrakeParams | None = None, design: str = "original"
) -> SymbolicModel:
    """Return the symbolic model ``name`` built for the structure of ``params``.

    ``design`` names a passive variant (:data:`plant.designs.DESIGNS`) for the model
    families that have them.

    Raises
    ------
    ModelError
        If ``name`` is not a registered model.
    """
    if name not in _REGISTRY:
        raise unknown_choice("model", name, _REGISTRY)
    return _REGISTRY[name](params or BrakeParams(), design)
