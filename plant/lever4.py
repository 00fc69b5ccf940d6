"""The reduced four-magnet lever model ``four-magnet-lever`` (docs/model_notes.md).

Four quarter models (3.3), magnets A (left front), B (left rear), C (right front),
D (right rear), each in its own (mirrored) sign convention, coupled by a modal frame
(:class:`plant.modal_frame.ModalFrame`), one flux per magnet, and the electrical netlist
of the design with the loop currents eliminated exactly. It is built by the one lever
builder :func:`plant.lever.build_lever_model` (the double model is its N = 2 case).

Frame modes (frame-only frequencies, thesis 2.3 and Fig. 5.2; sign patterns over
(alpha_A, alpha_B, alpha_C, alpha_D)):

==========  ==============  ========  =====================================================
name        pattern         default   meaning
==========  ==============  ========  =====================================================
``asym1``   (+, -, -, +)    8 Hz      1st asymmetric: left opposite right, front opposite rear
``sym1``    (+, +, +, +)    18 Hz     1st symmetric (variant ``inphase``; see below)
``asym2``   (+, +, -, -)    28 Hz     2nd asymmetric: front = rear, left opposite right
``sym2``    (+, -, +, -)    40 Hz     completes the basis (not among the thesis' modes)
==========  ==============  ========  =====================================================

The symmetric mode's shape is not fixed by the text (the figures 2.12/5.2 show it only as
a picture): in the ``inphase`` variant the front and rear magnets of a side deflect
alike, (+,+,+,+); in the ``counterphase`` variant front and rear deflect oppositely,
(+,-,+,-). The other pattern becomes ``sym2``. Four magnets need four modes for a
complete coupling matrix; the fourth is a higher symmetric mode, placed at 40 Hz by
default (above the four modes the thesis tracks) and a parameter like the others.

Wiring and patterns: a series loop of two magnets that move oppositely in a pattern keeps
its current constant, which amplifies that pattern by (1 + 2e) as in the double series
model; magnets that move alike act as if in parallel. Original (A+D, B+C) amplifies
(+,+,-,-) and (+,-,+,-); Design 3 (A+B, C+D) amplifies (+,-,-,+) and (+,-,+,-).

Lateral friction is always part of this model (its share ``kappa`` is a parameter, so
speed x kappa maps need one model): damping l^2 kappa mu F_N / |v| per lever in the
linearisation. By default (``lateral_law="split"``) kappa is the share of the normal force
on contacts with Coulomb friction along the sliding velocity; the rest carries
longitudinal friction only, like the intermediate elements (3.8).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from plant.designs import Design, design_by_name
from plant.eigen import DEFAULT_PATTERNS
from plant.electrical import netlist_by_name
from plant.errors import ParameterError, unknown_choice
from plant.lever import LeverOptions, build_lever_model
from plant.modal_frame import ModalFrame
from plant.model_info import LeverInfo
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel

__all__ = [
    "FOUR_MAGNETS",
    "KAPPA_CALIBRATED",
    "KAPPA_OPTIONS",
    "LATERAL_LAWS",
    "MODEL_NAME",
    "PATTERNS",
    "SYM_SHAPES",
    "FrameParams",
    "four_magnet_lever_model",
    "four_magnet_patterns",
]

MODEL_NAME = "four-magnet-lever"
"""Registry name of the model."""

FOUR_MAGNETS: tuple[str, ...] = ("A", "B", "C", "D")
"""Magnet order: A left front, B left rear, C right front, D right rear."""

_FOUR = DEFAULT_PATTERNS[4]
PATTERNS: dict[str, tuple[int, ...]] = {
    "asym1": _FOUR["asym1"],
    "asym2": _FOUR["asym2"],
    "inphase": _FOUR["sym1"],
    "counterphase": _FOUR["sym2"],
}
"""Sign patterns over (A, B, C, D), each magnet in its own sign convention (the
four-magnet patterns of :data:`plant.eigen.DEFAULT_PATTERNS`; ``inphase`` and
``counterphase`` are the two shape variants of the symmetric modes)."""

SYM_SHAPES: tuple[str, ...] = ("inphase", "counterphase")
"""The two documented variants of the 1st symmetric mode's shape."""

KAPPA_OPTIONS: dict[str, float] = {
    "none": 0.0,
    "full": 1.0,
    "calibrated": 0.15,
}
"""Named lateral-friction shares: none (kappa = 0, lateral friction neglected as in
chapter 4), full (kappa = 1, the whole normal force carries lateral Coulomb friction at
the lever tip) and calibrated (the default of preset ``thesis-ch5-lever4``, chosen for the
default ``inphase`` frame from the Fig. 5.3 window by
experiments/lever4/calibrate_kappa.py; see docs/lever4.md)."""

KAPPA_CALIBRATED: dict[str, float] = {"inphase": 0.15, "counterphase": 0.11}
"""Calibrated kappa per shape variant of the 1st symmetric mode (Fig. 5.3 window:
inphase 0.145-0.155 by the two scores, counterphase 0.110)."""


def four_magnet_patterns(sym_shape: str = "inphase") -> dict[str, tuple[int, ...]]:
    """Named sign patterns of the four frame modes, in frequency order.

    Parameters
    ----------
    sym_shape : {"inphase", "counterphase"}
        Shape of the 1st symmetric mode; the other symmetric pattern is ``sym2``.

    Returns
    -------
    dict of str to tuple of int
        ``asym1``, ``sym1``, ``asym2``, ``sym2`` -> sign vector over (A, B, C, D).
    """
    if sym_shape not in SYM_SHAPES:
        raise unknown_choice("sym_shape", sym_shape, SYM_SHAPES)
    other = "counterphase" if sym_shape == "inphase" else "inphase"
    return {
        "asym1": PATTERNS["asym1"],
        "sym1": PATTERNS[sym_shape],
        "asym2": PATTERNS["asym2"],
        "sym2": PATTERNS[other],
    }


def _positive(name: str, value: float, unit: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
        math.isfinite(value) and value > 0.0
    ):
        raise ParameterError(
            f"frame parameter {name!r} = {value!r} {unit} is outside its allowed range "
            "(0, inf)"
        )


@dataclass(frozen=True)
class FrameParams:
    """Frame-only modes of the four-magnet lever model.

    Attributes
    ----------
    f_asym1, f_sym1, f_asym2, f_sym2 : float
        Frame-only natural frequencies (Hz) of the modes ``asym1`` (+,-,-,+),
        ``sym1``, ``asym2`` (+,+,-,-) and ``sym2``. Thesis 2.3 / Fig. 5.2: 8, 18, 28 Hz;
        ``sym2`` completes the basis (40 Hz, an assumption). With magnets on, magnetic
        centring raises them (docs/model_notes.md: 8/18/28 -> about 14-17/21-24/30-32 Hz).
    sym_shape : {"inphase", "counterphase"}
        Shape of the 1st symmetric mode: (+,+,+,+) or (+,-,+,-).
    lever_ref : float
        Lateral lever (m) at which the frequencies are quoted (Table 4.1: a = 0.15 m);
        the modal stiffness m_MG lever_ref^2 omega^2 does not change with ``a``.
    """

    f_asym1: float = 8.0
    f_sym1: float = 18.0
    f_asym2: float = 28.0
    f_sym2: float = 40.0
    sym_shape: str = "inphase"
    lever_ref: float = 0.15

    def __post_init__(self) -> None:
        for name in ("f_asym1", "f_sym1", "f_asym2", "f_sym2"):
            _positive(name, getattr(self, name), "Hz")
        _positive("lever_ref", self.lever_ref, "m")
        if self.sym_shape not in SYM_SHAPES:
            raise ParameterError(
                f"frame parameter 'sym_shape' = {self.sym_shape!r} is not allowed; "
                f"expected one of {', '.join(SYM_SHAPES)}"
            )

    @property
    def patterns(self) -> dict[str, tuple[int, ...]]:
        """Mode name -> sign pattern over (A, B, C, D)."""
        return four_magnet_patterns(self.sym_shape)

    @property
    def frequencies_hz(self) -> dict[str, float]:
        """Mode name -> frame-only frequency (Hz)."""
        return {"asym1": self.f_asym1, "sym1": self.f_sym1, "asym2": self.f_asym2,
                "sym2": self.f_sym2}

    def frame(self, stiffness_factor: float = 1.0) -> ModalFrame:
        """The modal frame with a design's stiffness factor."""
        pats, freqs = self.patterns, self.frequencies_hz
        return ModalFrame(
            [pats[k] for k in pats], [freqs[k] for k in pats],
            lever_ref=self.lever_ref, stiffness_factor=stiffness_factor,
        )


LATERAL_LAWS: tuple[str, ...] = ("split", "vector")
"""How kappa enters the friction law (:class:`plant.lever.LeverOptions`); ``split`` is
the default of this model."""


def _options(params: BrakeParams, lateral_law: str) -> LeverOptions:
    if lateral_law not in LATERAL_LAWS:
        raise unknown_choice("lateral_law", lateral_law, LATERAL_LAWS)
    return LeverOptions(
        damping_convention=params.damping_convention,
        friction_law=params.friction_law,
        mu_level=params.mu_level,
        lateral_friction=True,
        lateral_law=lateral_law,
        mu_table=params.friction_table(),
    )


@lru_cache(maxsize=64)
def _cached(design: Design, frame: FrameParams, options: LeverOptions) -> SymbolicModel:
    netlist = netlist_by_name(design.netlist or "original")
    lever_factor = design.lever_factor

    def scale_lever(P: dict[str, ca.SX]) -> dict[str, ca.SX]:
        if lever_factor != 1.0:
            P["a"] = lever_factor * P["a"]
        return P

    return build_lever_model(
        MODEL_NAME, frame.frame(design.stiffness_factor), netlist, options,
        magnet_names=FOUR_MAGNETS, param_map=scale_lever,
        info=LeverInfo(design=design.name, frame=frame, sign_patterns=frame.patterns,
                       lever_factor=lever_factor, stiffness_factor=design.stiffness_factor),
    )


def four_magnet_lever_model(
    params: BrakeParams | None = None,
    design: str | Design = "original",
    frame: FrameParams | None = None,
    lateral_law: str = "split",
    cylinder_inputs: bool = False,
    loop_sources: bool = False,
) -> SymbolicModel:
    """Return the (cached) four-magnet lever model for a design.

    Parameters
    ----------
    params : BrakeParams, optional
        Sets the structure (damping convention, friction law and level); the numbers
        enter through :func:`plant.symbolic.pack_params` as for every model. Lateral
        friction is always included; its share is ``params.kappa``.
    design : str or Design
        ``original`` (A+D, B+C), ``d1`` (stiffness x 1.2), ``d2`` (lever a x factor),
        ``d3`` (A+B, C+D), ``parallel`` (four loops), see :mod:`plant.designs`. The
        design's factors are part of the model: pack the *unchanged* params.
    frame : FrameParams, optional
        Frame modes (default 8/18/28/40 Hz, ``inphase`` symmetric shape).
    lateral_law : {"split", "vector"}
        ``split`` (default): a share kappa of the normal force has Coulomb friction
        along the sliding velocity, the rest longitudinal friction only (like the
        intermediate elements, (3.8)); with kappa = 0 the friction is exactly chapter
        4's. ``vector``: the whole friction force along the sliding velocity with its
        lateral component scaled by kappa. Both have the same linearisation.
    cylinder_inputs : bool
        One input ``F_cyl_<m>`` per magnet added to its normal force (individually
        controlled cylinders, plant/actuators.py); default False.

    Returns
    -------
    SymbolicModel
        States alpha_j, omega_j, phi_j for j = A, B, C, D; ``info.sign_patterns``
        holds the mode patterns read by :mod:`plant.eigen` and :mod:`plant.symmetry`.
    """
    params = params or BrakeParams()
    d = design if isinstance(design, Design) else design_by_name(design)
    opts = _options(params, lateral_law)
    if cylinder_inputs:
        opts = dataclasses.replace(opts, cylinder_inputs=True)
    if loop_sources:
        opts = dataclasses.replace(opts, loop_sources=True)
    return _cached(d, frame or FrameParams(), opts)
