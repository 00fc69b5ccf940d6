"""Actuator submodels for active damping: a DC converter (voltage) and a pneumatic
cylinder, as validated parameter sets with their static relations.

They are composed onto a plant model by :mod:`plant.actuation`.

Voltage supply (DC converter between the train battery and the coils)::

    u_in   = clip(u_cmd, 0, u_max)
    u_del  = 2 u_pade - u_in,  u_pade' = (u_in - u_pade) / (T_delay / 2)   (Padé, optional)
    u_conv' = (u_del - u_conv) / T_conv                                     (first-order lag)

Pneumatic cylinder (proportional valve + chamber, first order with a rate limit)::

    p_in   = clip(p_cmd, 0, p_max)
    p_cyl' = clip((p_in - p_cyl) / T_p, -dp_max, dp_max)
    F_cyl  = p_cyl A_cyl - k_cyl (s_z + l_s1 - l_s2)                        (2.1)

and F_cyl adds to the normal force of every magnet (1.1) (one valve feeds all cylinders;
per-magnet pressures would need one F_cyl parameter per magnet in the base model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from plant.errors import ParameterError
from plant.units import BAR

__all__ = ["PneumaticCylinder", "VoltageSupply"]


def _check_fields(obj, positive: tuple[str, ...], nonneg: tuple[str, ...] = ()) -> None:
    for f in fields(obj):
        value = getattr(obj, f.name)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(
                f"{type(obj).__name__}.{f.name} must be a number, got {value!r}"
            )
        v = float(value)
        if not math.isfinite(v):
            raise ParameterError(f"{type(obj).__name__}.{f.name} = {value!r} is not finite")
        if f.name in positive and v <= 0.0:
            raise ParameterError(
                f"{type(obj).__name__}.{f.name} = {value!r} is outside its allowed range "
                "(0, inf)"
            )
        if f.name in nonneg and v < 0.0:
            raise ParameterError(
                f"{type(obj).__name__}.{f.name} = {value!r} is outside its allowed range "
                "[0, inf)"
            )


@dataclass(frozen=True)
class VoltageSupply:
    """DC converter between the train battery and the coils.

    Attributes
    ----------
    u_max : float
        Largest output voltage (V); the output is limited to [0, u_max]. Default 180 V,
        so the nominal 100 V (Table 4.1) and 120 V (Table 5.1) leave room both ways.
    T_conv : float
        Time constant of the first-order converter lag (s). Default 1 ms (a converter
        with a bandwidth of about 160 Hz, well above the 25-28 Hz vibration).
    T_delay : float
        Dead time (s) represented by a first-order Padé approximant (one extra state);
        0 (default) for none.
    """

    u_max: float = 180.0
    T_conv: float = 1.0e-3
    T_delay: float = 0.0

    def __post_init__(self) -> None:
        _check_fields(self, positive=("u_max", "T_conv"), nonneg=("T_delay",))


@dataclass(frozen=True)
class PneumaticCylinder:
    """Actuation cylinder (single acting, spring return) with valve and chamber.

    Defaults are chosen (not taken from the thesis, which gives only F_cyl = 3000 N in
    Table 5.1 and 6.8 bar in Fig. 2.4) so that 6.8 bar gives 3000 N:
    6.8e5 Pa * 0.006 m^2 - 10 800 N/m * 0.1 m = 4080 N - 1080 N.

    Attributes
    ----------
    A_cyl : float
        Piston area (m^2). Default 0.006 (87 mm bore).
    k_cyl : float
        Combined stiffness of the two return springs (N/m). Default 10 800.
    s_z : float
        Cylinder position in the braking state (m); the brake travels 0.1 m onto the
        rail (Fig. 2.4(a)).
    l_s : float
        Installation minus nominal length of the springs, l_s1 - l_s2 (m). Default 0.
    p_max : float
        Largest chamber pressure (Pa). Default 10 bar.
    T_p : float
        Time constant of valve + chamber (s). Default 30 ms (a fast proportional valve
        into a small chamber; the field-test pressure build-up takes about 1 s).
    dp_max : float
        Largest pressure rate (Pa/s). Default 50 bar/s.
    """

    A_cyl: float = 6.0e-3
    k_cyl: float = 10_800.0
    s_z: float = 0.1
    l_s: float = 0.0
    p_max: float = 10.0 * BAR
    T_p: float = 0.03
    dp_max: float = 50.0 * BAR

    def __post_init__(self) -> None:
        _check_fields(self, positive=("A_cyl", "p_max", "T_p", "dp_max"), nonneg=("k_cyl",))

    @property
    def spring_force(self) -> float:
        """Return force of the springs k_cyl (s_z + l_s1 - l_s2) (N)."""
        return self.k_cyl * (self.s_z + self.l_s)

    def force(self, p_cyl):
        """Cylinder force (2.1) F_cyl = p_cyl A_cyl - k_cyl (s_z + l_s1 - l_s2) (N)."""
        return p_cyl * self.A_cyl - self.spring_force

    def pressure_for_force(self, F_cyl: float) -> float:
        """Chamber pressure (Pa) that gives the cylinder force ``F_cyl`` (N)."""
        p = (float(F_cyl) + self.spring_force) / self.A_cyl
        if not 0.0 < p < self.p_max:
            raise ParameterError(
                f"F_cyl = {F_cyl:g} N needs a cylinder pressure of {p / BAR:.3g} bar, outside "
                f"(0, p_max = {self.p_max / BAR:g} bar); change F_cyl or the cylinder"
            )
        return p
