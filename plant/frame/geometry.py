"""Geometry and section properties of the four-magnet brake frame (thesis ch. 3.1.2, 5).

Coordinate system (SI, m): origin in the rail-top plane at the centre of the frame,
``x`` forward (direction of travel, front magnets A and C at x > 0), ``y`` to the left
(left rail at y > 0, magnets A and B), ``z`` upwards. Magnets: A left front, B left rear,
C right front, D right rear. Endpiece j1 is the *outward* endpiece (towards the frame end,
where the track rod and actuation cylinder sit), j2 the *inward* one, jZG the centre
intermediate element at the longitudinal distance ``e_x`` from j1 towards j2.

Where the numbers come from (defaults of :class:`FrameGeometry`):

- ``gauge`` 1.435 m: standard gauge; rails are centred at ``±(gauge + rail_head_width)/2``
  with the UIC 60 head width 0.072 m (assumed rail profile), i.e. ±0.7535 m.
- ``e_x`` 0.31 m: Table 5.1 / Appendix B.1 (the centre intermediate element).
- ``magnet_length`` 0.70 m and ``endpiece_inset`` 0.04 m (assumed): they place jZG
  (e_x from j1) at the magnet centre, as Appendix B.1 states, and the centre of the front
  magnet 0.35 m behind the front track rod / stop line, matching the lever
  ``l = 0.337 m`` of Table 4.1.
- ``magnet_gap`` 0.20 m between the inward ends of front and rear magnets (assumed).
- ``magnet_mass`` 80 kg (assumed): with the beams and rods the frame weighs ≈ 400 kg, four
  times the quarter-brake mass 100 kg implied by Table 4.1 (I_MG,0 = m·a² = 2.25 kg·m²).
- ``stop_lever`` a = 0.15 m: Table 4.1 (lateral distance of the stop inward of the rail).
- heights of magnet axis, beams, rods, stops and cylinders: assumed (typical brake).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from plant.errors import ParameterError
from plant.frame._validate import check_range

__all__ = [
    "MAGNETS",
    "FrameGeometry",
    "FrameSections",
    "Section",
    "rectangular_section",
    "stiff_bracket_section",
    "stiff_magnet_section",
]

#: Magnet names in the order used by every array in this sub-package.
MAGNETS: tuple[str, str, str, str] = ("A", "B", "C", "D")


@dataclass(frozen=True)
class Section:
    """Cross-section and material of a beam member.

    Attributes
    ----------
    A : float
        Cross-section area (m²), > 0.
    Iy : float
        Second moment of area about the local y axis (m⁴), > 0. For horizontal members
        local z is vertical, so ``Iy`` governs *vertical* bending.
    Iz : float
        Second moment of area about the local z axis (m⁴), > 0; for horizontal members it
        governs *horizontal (lateral / in-plane)* bending.
    J : float
        Torsion constant (m⁴), > 0.
    E : float
        Young's modulus (Pa), default steel 2.1e11.
    G : float
        Shear modulus (Pa), default steel 8.1e10.
    rho : float
        Density (kg/m³), ≥ 0 (0 gives a massless connector), default steel 7850.
    extra_mass_per_length : float
        Non-structural mass smeared along the member (kg/m), ≥ 0.
    """

    A: float
    Iy: float
    Iz: float
    J: float
    E: float = 2.1e11
    G: float = 8.1e10
    rho: float = 7850.0
    extra_mass_per_length: float = 0.0

    def __post_init__(self) -> None:
        for name in ("A", "Iy", "Iz", "J", "E", "G"):
            check_range("Section", name, getattr(self, name), 0.0, 1e15)
        check_range("Section", "rho", self.rho, 0.0, 1e5, lo_open=False)
        check_range(
            "Section", "extra_mass_per_length", self.extra_mass_per_length, 0.0, 1e5,
            lo_open=False,
        )

    @property
    def mass_per_length(self) -> float:
        """Total mass per length ``rho·A + extra_mass_per_length`` (kg/m)."""
        return self.rho * self.A + self.extra_mass_per_length

    def scaled(self, stiffness: float = 1.0) -> Section:
        """Copy with all stiffness properties (A excluded from mass) scaled.

        Parameters
        ----------
        stiffness : float
            Factor on ``E`` and ``G`` (mass unchanged), > 0 (Design 1 uses 1.2).
        """
        check_range("Section.scaled", "stiffness", stiffness, 0.0, 1e6)
        return Section(
            self.A, self.Iy, self.Iz, self.J, self.E * stiffness, self.G * stiffness,
            self.rho, self.extra_mass_per_length,
        )


def rectangular_section(width: float, height: float, **kwargs: float) -> Section:
    """Solid rectangular section (width along local y, height along local z).

    Parameters
    ----------
    width, height : float
        Dimensions (m), > 0.
    **kwargs
        Passed to :class:`Section` (E, G, rho, extra_mass_per_length).

    Returns
    -------
    Section
        With ``Iz = h·b³/12`` (bending in the width direction), ``Iy = b·h³/12`` and the
        Saint-Venant torsion constant ``J ≈ β·a·c³`` (a ≥ c, Roark's approximation).
    """
    check_range("rectangular_section", "width", width, 0.0, 10.0)
    check_range("rectangular_section", "height", height, 0.0, 10.0)
    a, c = max(width, height), min(width, height)
    beta = 1.0 / 3.0 - 0.21 * (c / a) * (1.0 - (c / a) ** 4 / 12.0)
    return Section(
        A=width * height,
        Iy=width * height**3 / 12.0,
        Iz=height * width**3 / 12.0,
        J=beta * a * c**3,
        **kwargs,
    )


@dataclass(frozen=True)
class FrameGeometry:
    """Rectangular four-magnet brake frame (see the module docstring for sources).

    Attributes
    ----------
    gauge : float
        Track gauge (m), (1.0, 2.0]; default 1.435.
    rail_head_width : float
        Rail head width (m), (0, 0.2]; rail centres at ±(gauge + head)/2. Default 0.072.
    magnet_length : float
        Length of one magnet (m), (0.2, 2.0]; default 0.70.
    endpiece_inset : float
        Distance of the endpiece contact points j1/j2 from the magnet ends (m), (0, 0.2].
    e_x : float
        Longitudinal distance of the intermediate contact jZG from j1 (m), (0, L - 2·inset).
        Table 5.1: 0.31.
    magnet_gap : float
        Clear distance between front and rear magnets of one side (m), (0, 2].
    magnet_mass : float
        Mass of one magnet (m), (0, 1000] kg; default 80.
    magnet_width, magnet_height : float
        Block dimensions of a magnet for its inertia (m), (0, 0.5].
    magnet_axis_height : float
        Height of the magnet centroid above the rail top (m), (0, 0.5].
    beam_height : float
        Height of the connecting-beam axis above the rail top (m), (0, 1].
    rod_height : float
        Height of the track-rod axis above the rail top (m), (0, 1].
    stop_lever : float
        Lateral distance ``a`` of each mechanical stop inward from its rail centre (m),
        [0, half rail distance). Table 4.1: 0.15. Design 2 makes it smaller.
    stop_height : float
        Height of the stop contact above the rail top (m), (0, 1].
    cylinder_height : float
        Height of the actuation-cylinder mounting points (m), (0, 1].
    n_beam_elements, n_rod_segment_elements : int
        Elements per connecting beam and per track-rod segment (between rod end, stop and
        centre), ≥ 1.
    """

    gauge: float = 1.435
    rail_head_width: float = 0.072
    magnet_length: float = 0.70
    endpiece_inset: float = 0.04
    e_x: float = 0.31
    magnet_gap: float = 0.20
    magnet_mass: float = 80.0
    magnet_width: float = 0.12
    magnet_height: float = 0.12
    magnet_axis_height: float = 0.06
    beam_height: float = 0.16
    rod_height: float = 0.16
    stop_lever: float = 0.15
    stop_height: float = 0.16
    cylinder_height: float = 0.12
    n_beam_elements: int = 6
    n_rod_segment_elements: int = 3

    def __post_init__(self) -> None:
        own = "FrameGeometry"
        check_range(own, "gauge", self.gauge, 1.0, 2.0)
        check_range(own, "rail_head_width", self.rail_head_width, 0.0, 0.2)
        check_range(own, "magnet_length", self.magnet_length, 0.2, 2.0)
        check_range(own, "endpiece_inset", self.endpiece_inset, 0.0, 0.2)
        span = self.magnet_length - 2.0 * self.endpiece_inset
        if not span > 0.0:
            raise ParameterError(
                f"{own}.endpiece_inset = {self.endpiece_inset!r} leaves no room between "
                f"the endpieces of a {self.magnet_length} m magnet"
            )
        check_range(own, "e_x", self.e_x, 0.0, span)
        if math.isclose(self.e_x, span):
            raise ParameterError(f"{own}.e_x = {self.e_x!r} coincides with the inward endpiece")
        check_range(own, "magnet_gap", self.magnet_gap, 0.0, 2.0)
        check_range(own, "magnet_mass", self.magnet_mass, 0.0, 1000.0)
        for name in ("magnet_width", "magnet_height", "magnet_axis_height"):
            check_range(own, name, getattr(self, name), 0.0, 0.5)
        for name in ("beam_height", "rod_height", "stop_height", "cylinder_height"):
            check_range(own, name, getattr(self, name), 0.0, 1.0)
        check_range(own, "stop_lever", self.stop_lever, 0.0, self.rail_y, lo_open=False)
        if math.isclose(self.stop_lever, self.rail_y):
            raise ParameterError(f"{own}.stop_lever = {self.stop_lever!r} puts both stops at y = 0")
        for name in ("n_beam_elements", "n_rod_segment_elements"):
            v = getattr(self, name)
            if not (isinstance(v, int) and 1 <= v <= 100):
                raise ParameterError(f"{own}.{name} = {v!r} must be an integer in [1, 100]")

    @property
    def rail_y(self) -> float:
        """Lateral position of the left rail centre (m); the right rail is at −rail_y."""
        return 0.5 * (self.gauge + self.rail_head_width)

    @property
    def x_outer(self) -> float:
        """Longitudinal position of the front frame end / front track rod (m)."""
        return 0.5 * self.magnet_gap + self.magnet_length

    def side_y(self, magnet: str) -> float:
        """Lateral rail-centre position of ``magnet`` (m)."""
        return self.rail_y if magnet in ("A", "B") else -self.rail_y

    def front_sign(self, magnet: str) -> float:
        """+1 for the front magnets A, C and −1 for the rear magnets B, D."""
        if magnet not in MAGNETS:
            raise ValueError(f"magnet = {magnet!r} must be one of {MAGNETS}")
        return 1.0 if magnet in ("A", "C") else -1.0

    def contact_x(self, magnet: str) -> dict[str, float]:
        """Longitudinal positions (m) of the contact points ``1``, ``2`` and ``ZG``."""
        s = self.front_sign(magnet)
        x1 = s * (self.x_outer - self.endpiece_inset)
        x2 = s * (0.5 * self.magnet_gap + self.endpiece_inset)
        return {"1": x1, "2": x2, "ZG": x1 - s * self.e_x}

    def magnet_centre_x(self, magnet: str) -> float:
        """Longitudinal position of the magnet centroid (m)."""
        return self.front_sign(magnet) * (0.5 * self.magnet_gap + 0.5 * self.magnet_length)

    @property
    def magnet_inertia(self) -> tuple[float, float, float]:
        """Principal inertias (Ixx, Iyy, Izz) of one magnet about its centroid (kg·m²)."""
        m, L, b, h = self.magnet_mass, self.magnet_length, self.magnet_width, self.magnet_height
        return (m * (b * b + h * h) / 12.0, m * (L * L + h * h) / 12.0,
                m * (L * L + b * b) / 12.0)


def stiff_magnet_section() -> Section:
    """Flexible stand-in for a magnet segment (the model before rigid magnets).

    Solid steel core 0.12 m × 0.12 m, stiffness × 10, massless (the magnet mass is a
    rigid body at the centroid). With it the frame's modes sit 0.05–0.3 % below those of
    exactly rigid magnets (docs/frame.md, "Beam-model regression").
    """
    return rectangular_section(0.12, 0.12, rho=0.0).scaled(10.0)


def stiff_bracket_section() -> Section:
    """Flexible stand-in for a bracket: solid 0.08 m × 0.08 m, stiffness × 10, massless."""
    return rectangular_section(0.08, 0.08, rho=0.0).scaled(10.0)


@dataclass(frozen=True)
class FrameSections:
    """Section properties of all member types.

    Attributes
    ----------
    beam : Section
        Longitudinal connecting beams (one per side, front magnet centre to rear magnet
        centre).
    rod : Section
        Front and rear track rods (left to right at the frame ends).
    magnet : Section or None
        ``None`` (default): each magnet is an exactly rigid body (its mass and inertia at
        the centroid, contact points and bracket ends as rigid offsets). A
        :class:`Section` gives a chain of massless elastic segments instead
        (:func:`stiff_magnet_section` is the former default).
    bracket : Section or None
        Brackets between the beam/rod axes and the magnet axis: ``None`` (default) rigid,
        or a massless elastic :class:`Section` (:func:`stiff_bracket_section`).
    """

    beam: Section
    rod: Section
    magnet: Section | None = None
    bracket: Section | None = None

    def scaled(self, stiffness: float) -> FrameSections:
        """All sections with stiffness scaled by ``stiffness`` at equal mass (Design 1).

        Rigid parts (``None``) stay rigid.
        """
        return FrameSections(
            self.beam.scaled(stiffness), self.rod.scaled(stiffness),
            None if self.magnet is None else self.magnet.scaled(stiffness),
            None if self.bracket is None else self.bracket.scaled(stiffness),
        )
