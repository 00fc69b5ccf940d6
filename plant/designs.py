"""Passive design variants (thesis chapter 6) as named, composable modifications.

A :class:`Design` changes the wiring (netlist of the four-magnet models), scales the
frame stiffness at equal mass (Design 1: +20 %), or moves the stops (Design 2: smaller
lateral lever ``a``). Each model family decides how a field applies to it; for the
chapter-3 lever models the stiffness factor scales C_rot and the lever factor scales
``a`` (and with it I_MG,0 = m_MG a^2, as in Fig. 4.4(d)).
"""

from __future__ import annotations

from dataclasses import dataclass

from plant.errors import ModelError
from plant.params import BrakeParams

__all__ = ["DESIGNS", "Design", "apply_lever_design", "design_by_name"]


@dataclass(frozen=True)
class Design:
    """A passive design variant.

    Attributes
    ----------
    name : str
        Short name (``original``, ``d1`` ...).
    description : str
        What it changes, with the thesis section.
    netlist : str or None
        Netlist of the four-magnet models (None: the model's original wiring).
    stiffness_factor : float
        Factor on the frame stiffness at equal mass (-).
    lever_factor : float
        Factor on the lateral lever ``a`` between stop line and rail (-).
    """

    name: str
    description: str
    netlist: str | None = None
    stiffness_factor: float = 1.0
    lever_factor: float = 1.0


DESIGNS: dict[str, Design] = {
    "original": Design("original", "Original design: diagonal pairs A+D, B+C in series (3.3.2)"),
    "d1": Design("d1", "Design 1: frame stiffness +20 % at equal mass (6.1)",
                 stiffness_factor=1.2),
    "d2": Design("d2", "Design 2: stops repositioned outwards, lateral lever a halved (6.1, "
                 "Fig. 6.1; factor 0.5 assumed, the four-magnet lever is stable at the "
                 "calibrated kappa for factors <= 0.7)", lever_factor=0.5),
    "d3": Design("d3", "Design 3: lengthwise pairs A+B, C+D in series (6.1)", netlist="d3"),
    "parallel": Design("parallel", "All four coils in parallel (reference)",
                       netlist="parallel4"),
}


def design_by_name(name: str) -> Design:
    """Return the named design; the error lists the valid names."""
    try:
        return DESIGNS[name]
    except KeyError:
        raise ModelError(
            f"design {name!r} is unknown; expected one of {', '.join(DESIGNS)}"
        ) from None


def apply_lever_design(design: Design, params: BrakeParams) -> BrakeParams:
    """Apply a design's stiffness and lever factors to lever-model parameters."""
    changes = {}
    if design.stiffness_factor != 1.0:
        changes["C_rot"] = params.C_rot * design.stiffness_factor
    if design.lever_factor != 1.0:
        changes["a"] = params.a * design.lever_factor
    return params.replace(**changes) if changes else params
