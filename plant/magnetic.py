"""Magnetic submodel: air gap, reluctance, flux dynamics and forces from co-energy.

One magnetic circuit per function call (the lever models have one per magnet, the frame
model two per magnet, one at each endpiece (3.15)):

- effective air gap (3.11): s(y, z) = a_hyp sqrt(b_hyp^2 + y^2) / b_hyp + 2 z + a_0,
- air-gap reluctance (3.10): R_m,ls = s / (mu_0 A),
- Ampère's law with eddy currents (3.9)/(3.15): N i = (R_m,fe + R_m,ls) phi + G dphi/dt,
- forces (3.13)/(3.14)/(3.16)/(3.17): F_A = phi^2 / (2 mu_0 A) ds/dq for q = y, z.

Reading (docs/model_notes.md): R_m,fe = R_m,0 and the vertical offset enters as 2 z_0 + a_0,
so with z = z_0 = 0 the gap at y = 0 is a_hyp + a_0 = 0.1 mm for Table 4.1. With
ds/dz = 2 the attraction is F_A,z = phi^2 / (mu_0 A). F_A,y has the sign of y; the
mechanics applies it as a restoring moment -l F_A,y (3.3).

All functions accept floats, numpy arrays and casadi expressions.
"""

from __future__ import annotations

__all__ = [
    "air_gap",
    "air_gap_dy",
    "air_gap_dz",
    "coenergy",
    "flux_rate",
    "force_y",
    "force_z",
    "reluctance_gap",
]


def air_gap(y, z, a_hyp, b_hyp, a0):
    """Effective air gap s(y, z) (m), (3.11); ``y`` lateral, ``z`` vertical offset (m)."""
    return a_hyp * (b_hyp**2 + y**2) ** 0.5 / b_hyp + 2.0 * z + a0


def air_gap_dy(y, a_hyp, b_hyp):
    """Partial derivative ds/dy (-) of (3.11)."""
    return a_hyp * y / (b_hyp * (b_hyp**2 + y**2) ** 0.5)


def air_gap_dz():
    """Partial derivative ds/dz (-) of (3.11): 2 (two pole air gaps in series)."""
    return 2.0


def reluctance_gap(s, mu0, A):
    """Air-gap reluctance R_m,ls = s / (mu_0 A) (A/(V s)), (3.10)."""
    return s / (mu0 * A)


def coenergy(phi, s, mu0, A):
    """Magnetic co-energy of the air gap W* = phi^2 s / (2 mu_0 A) (J), (3.12)."""
    return phi**2 * s / (2.0 * mu0 * A)


def force_y(phi, y, mu0, A, a_hyp, b_hyp):
    """Lateral magnetic force F_A,y = phi^2/(2 mu_0 A) ds/dy (N), (3.13)/(3.16)."""
    return phi**2 / (2.0 * mu0 * A) * air_gap_dy(y, a_hyp, b_hyp)


def force_z(phi, mu0, A):
    """Vertical attraction F_A,z = phi^2/(2 mu_0 A) ds/dz = phi^2/(mu_0 A) (N), (3.14)."""
    return phi**2 / (2.0 * mu0 * A) * air_gap_dz()


def flux_rate(phi, current, N, G, R_total):
    """dphi/dt (Wb/s) from Ampère's law (3.9): G dphi/dt = N i - R_m phi.

    ``R_total`` is R_m,fe + R_m,ls (A/(V s)).
    """
    return (N * current - R_total * phi) / G
