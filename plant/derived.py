"""Derived mechanical quantities, written once for floats, numpy arrays and casadi symbols.

:class:`plant.params.BrakeParams` exposes these as properties and the symbolic models
call the same functions on casadi expressions, so the numeric and symbolic values of a
derived quantity cannot disagree.
"""

from __future__ import annotations

__all__ = [
    "inertia",
    "lateral_stiffness",
    "natural_frequency",
    "rotational_damping",
    "rotational_stiffness",
]


def inertia(m_MG, a):
    """Moment of inertia I_MG,0 = m_MG a^2 (kg m^2) of a point mass at lever arm ``a``.

    Table 4.1 gives 2.25 kg m^2; (4.35) and (4.38) write m_MG a^2, so ``a`` changes I
    (Fig. 4.4(d)).
    """
    return m_MG * a**2


def rotational_stiffness(C_rot, c_rot0):
    """Rotational stiffness c_rot = C_rot c_rot,0 (N m/rad)."""
    return C_rot * c_rot0


def natural_frequency(c_rot, I):
    """Undamped natural frequency omega_0 = sqrt(c_rot / I) (rad/s), (3.1)/(4.20)."""
    return (c_rot / I) ** 0.5


def rotational_damping(D, c_rot, I, convention: str = "printed"):
    """Rotational damping d_rot (N m s/rad) for damping ratio ``D``.

    Parameters
    ----------
    D : float or array or casadi expression
        Damping ratio (-).
    c_rot : float or array or casadi expression
        Rotational stiffness (N m/rad).
    I : float or array or casadi expression
        Moment of inertia (kg m^2).
    convention : {"printed", "textbook"}
        ``printed`` is d_rot = 2 omega_0 D as (3.2)/(4.19) print it (docs/model_notes.md: only
        this reading reproduces the instability at C_rot = 1); ``textbook`` is
        d_rot = 2 I omega_0 D.
    """
    omega0 = natural_frequency(c_rot, I)
    if convention == "printed":
        return 2.0 * omega0 * D
    if convention == "textbook":
        return 2.0 * I * omega0 * D
    raise ValueError(f"damping_convention {convention!r}; expected 'printed' or 'textbook'")


def lateral_stiffness(value, rotational, b):
    """Lateral coupling of the double model: ``value`` or ``rotational / (2 b^2)``.

    Used for both c_x (from c_rot) and d_x (from d_rot): with the default the
    asymmetric and symmetric stiffnesses of (3.4)/(3.5) are equal, 2 c_x b^2 = c_rot.
    """
    if value is None:
        return rotational / (2.0 * b**2)
    return value
