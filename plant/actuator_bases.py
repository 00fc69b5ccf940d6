"""Base models prepared for individual actuators: one cylinder-force input per magnet
(:func:`individual_base`) or one source voltage per electrical loop
(:func:`loop_source_base`), for the ``*-individual`` and ``*-per-loop`` actuator sets of
:mod:`plant.actuation`."""

from __future__ import annotations

import dataclasses

from plant.errors import ModelError
from plant.frame.model import frame_model
from plant.lever import cached_lever_model
from plant.lever4 import FrameParams, four_magnet_lever_model
from plant.models import get_model, lever_options
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel

__all__ = ["individual_base", "loop_source_base"]


def individual_base(model_name: str, params: BrakeParams,
                    design: str = "original") -> SymbolicModel:
    """Model ``model_name`` with one cylinder-force input per magnet.

    The flexible frame ``four-magnet`` (one input per corner cylinder, any design),
    chapter-3 models (single, double-series, double-parallel; ``design`` must be
    ``original``, their variants are parameter changes) and the four-magnet lever models
    (``four-magnet-lever``, ``four-magnet-lever-counterphase``, any design).
    """
    get_model(model_name, params, design)  # checks the name and the design
    if model_name == "four-magnet":
        return frame_model(design, params, cylinder_inputs=True)
    if model_name.startswith("four-magnet-lever"):
        shape = "counterphase" if model_name.endswith("counterphase") else "inphase"
        return four_magnet_lever_model(params, design, FrameParams(sym_shape=shape),
                                       cylinder_inputs=True)
    opts = dataclasses.replace(lever_options(params), cylinder_inputs=True)
    return cached_lever_model(model_name, opts)


def loop_source_base(model_name: str, params: BrakeParams, design: str = "original",
                     cylinder_inputs: bool = False) -> SymbolicModel:
    """Model ``model_name`` with one source-voltage input ``u_src_<loop>`` per loop.

    The flexible frame ``four-magnet`` (``FrameOptions(loop_sources=True)``), the
    four-magnet lever models (loops A+D, B+C of the original wiring, A+B, C+D of Design
    3) and ``double-parallel`` (loops A, B) (``LeverOptions(loop_sources=True)``); not
    ``single`` or ``double-series`` (one loop). ``cylinder_inputs`` adds the per-magnet
    cylinder inputs as :func:`individual_base`.
    """
    get_model(model_name, params, design)  # checks the name and the design
    if model_name == "four-magnet":
        return frame_model(design, params, cylinder_inputs=cylinder_inputs,
                           loop_sources=True)
    if model_name.startswith("four-magnet-lever"):
        shape = "counterphase" if model_name.endswith("counterphase") else "inphase"
        return four_magnet_lever_model(params, design, FrameParams(sym_shape=shape),
                                       cylinder_inputs=cylinder_inputs, loop_sources=True)
    if model_name in ("single", "double-series"):
        raise ModelError(f"model {model_name!r} has one electrical loop; one source per "
                         "loop needs double-parallel or a four-magnet model")
    opts = dataclasses.replace(lever_options(params), cylinder_inputs=cylinder_inputs,
                               loop_sources=True)
    return cached_lever_model(model_name, opts)
