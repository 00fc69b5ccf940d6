"""Passive design variants (thesis chapter 6) as named, composable modifications.

A :class:`Design` changes the wiring (netlist of the four-magnet models), scales the
frame stiffness at equal mass (Design 1: +20 %), or moves the stops (Design 2: smaller
lateral lever ``a``). Each model family decides how a field applies to it; for the
chapter-3 lever models the stiffness factor scales C_rot and the lever factor scales
``a`` (and with it I_MG,0 = m_MG a^2, as in Fig. 4.4(d)).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from plant.electrical import NETLISTS, Loop, Netlist
from plant.errors import ModelError, unknown_choice
from plant.params import BrakeParams

__all__ = [
    "DESIGNS",
    "Design",
    "apply_lever_design",
    "design_by_name",
    "load_designs",
    "netlist_for",
    "parse_grouping",
]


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
        Netlist of the four-magnet models (None: the model's original wiring): a name of
        :data:`plant.electrical.NETLISTS` or a grouping like ``"A+B,C+D"`` (coils joined
        by ``+`` are in series in one loop, loops separated by ``,`` are in parallel).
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
        raise unknown_choice("design", name, DESIGNS) from None


def apply_lever_design(design: Design, params: BrakeParams) -> BrakeParams:
    """Apply a design's stiffness and lever factors to lever-model parameters."""
    changes = {}
    if design.stiffness_factor != 1.0:
        changes["C_rot"] = params.C_rot * design.stiffness_factor
    if design.lever_factor != 1.0:
        changes["a"] = params.a * design.lever_factor
    return params.replace(**changes) if changes else params


_MAGNET_INDEX = {"A": 0, "B": 1, "C": 2, "D": 3}


def parse_grouping(text: str) -> Netlist:
    """Netlist of the four-magnet models from a grouping like ``"A+D,B+C"``.

    Raises
    ------
    ModelError
        For unknown magnets or a grouping that does not hold each of A-D exactly once.
    """
    loops = []
    for part in text.replace(" ", "").split(","):
        names = [n for n in part.split("+") if n]
        bad = [n for n in names if n not in _MAGNET_INDEX]
        if bad or not names:
            raise ModelError(
                f"netlist grouping {text!r}: loop {part!r} must name magnets A, B, C, D "
                "joined by '+' (loops separated by ',')"
            )
        loops.append(Loop(tuple(_MAGNET_INDEX[n] for n in names)))
    net = Netlist(text, tuple(loops))
    net.validate(4)
    return net


def netlist_for(design: Design, default: str = "original") -> Netlist:
    """The netlist a design wires the four magnets with (named or a grouping)."""
    spec = design.netlist or default
    if spec in NETLISTS:
        return NETLISTS[spec]
    return parse_grouping(spec)


_DESIGN_KEYS = {"description", "netlist", "stiffness_factor", "lever_factor", "base"}


def load_designs(path: str | Path, register: bool = True) -> dict[str, Design]:
    """Read user design variants from a TOML file (``[designs.NAME]`` tables).

    Each table may set ``base`` (a registered design to start from, default
    ``original``), ``description``, ``netlist`` (name or grouping ``"A+B,C+D"``),
    ``stiffness_factor`` and ``lever_factor`` (> 0); factors multiply the base's.

    Parameters
    ----------
    path : str or Path
        TOML file.
    register : bool
        Also add the variants to :data:`DESIGNS` (so ``--design NAME`` finds them).

    Raises
    ------
    ModelError
        For a missing file, invalid TOML, unknown keys or bad values.
    """
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelError(f"design file {str(p)!r} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"design file {str(p)!r} is not valid TOML: {exc}") from None
    tables = data.get("designs", data)
    out: dict[str, Design] = {}
    for name, tab in tables.items():
        if not isinstance(tab, dict):
            raise ModelError(f"design file {str(p)!r}: {name!r} must be a table")
        unknown = sorted(set(tab) - _DESIGN_KEYS)
        if unknown:
            raise ModelError(f"design {name!r}: unknown key(s) {unknown}; expected "
                             f"{sorted(_DESIGN_KEYS)}")
        base = {**DESIGNS, **out}.get(tab.get("base", "original"))
        if base is None:
            raise ModelError(f"design {name!r}: base {tab.get('base')!r} is unknown")
        factors = {}
        for key in ("stiffness_factor", "lever_factor"):
            val = tab.get(key, 1.0)
            if isinstance(val, bool) or not isinstance(val, int | float) or not val > 0:
                raise ModelError(f"design {name!r}: {key} = {val!r} must be a number > 0")
            factors[key] = getattr(base, key) * float(val)
        netlist = tab.get("netlist", base.netlist)
        d = Design(str(name), str(tab.get("description", f"user design {name}")), netlist,
                   **factors)
        if netlist is not None:
            netlist_for(d)  # validate now
        out[str(name)] = d
    if register:
        DESIGNS.update(out)
    return out
