"""Flexible structure of the four-magnet brake frame (thesis 3.1.2, ch. 5–6; DESIGN.md §6).

Independent of the electro-magnetic core: geometry and sections
(:mod:`~plant.frame.geometry`), 3-D beam elements (:mod:`~plant.frame.beams`), assembly
with named points (:mod:`~plant.frame.assembly`), linear braking-state supports
(:mod:`~plant.frame.supports`), modal reduction (:mod:`~plant.frame.reduction`), mode
labels (:mod:`~plant.frame.modes`) and the tuned preset ``thesis-ch5``
(:mod:`~plant.frame.presets`). The symbolic ``four-magnet`` model with contacts, stops,
circuits and netlist is :mod:`plant.frame.model`; its analyses are in
:mod:`plant.frame.steady` (steady states), :mod:`plant.frame.linear_modes` (labelled
eigenmodes), :mod:`plant.frame.sweeps`, :mod:`plant.frame.stability_map`, and braking runs
in :mod:`plant.frame.manoeuvre` (import them
directly; they are not re-exported here to keep this package free of casadi). See
``NOTES.md`` for model notes.
"""

from plant.frame.assembly import FrameModel, assemble_frame
from plant.frame.geometry import MAGNETS, FrameGeometry, FrameSections, Section
from plant.frame.modes import ModeInfo, label_modes
from plant.frame.presets import PRESETS, FramePreset, braking_state_modes, tune_sections
from plant.frame.reduction import (
    ReducedFrame,
    convergence_study,
    full_modes,
    reduce_frame,
    supported_modes,
)
from plant.frame.supports import BrakingSupports, magnetic_centring_stiffness

__all__ = [
    "MAGNETS",
    "PRESETS",
    "BrakingSupports",
    "FrameGeometry",
    "FrameModel",
    "FramePreset",
    "FrameSections",
    "ModeInfo",
    "ReducedFrame",
    "Section",
    "assemble_frame",
    "braking_state_modes",
    "convergence_study",
    "full_modes",
    "label_modes",
    "magnetic_centring_stiffness",
    "reduce_frame",
    "supported_modes",
    "tune_sections",
]
