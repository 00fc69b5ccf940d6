"""Mechanical submodels: lever (quarter) models and their frame couplings.

Every magnet j of a lever model is the rigid lever of Fig. 3.4 with deflection alpha_j,
moment of inertia I_MG,0 = m_MG a^2 about the moved joint, and the moments of its contact
forces. The magnets are coupled by a frame: mass, stiffness and damping matrices
(M, K, D_m) in the coordinates alpha = (alpha_1 ... alpha_n), each magnet in its own
(mirrored) sign convention, so that

    M alpha'' + D_m alpha' + K alpha = moments of friction and magnetic forces.

- single magnet (3.3): M = I, K = c_rot, D_m = d_rot;
- double magnet (3.4)/(3.5): relative stiffness c_rot/2 (symmetric) and b^2 c_x
  (asymmetric), and the same for damping with d_rot/2 and b^2 d_x.

The N-magnet frame of the four-magnet lever model plugs in through the same
:class:`LeverFrame` protocol.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import casadi as ca

from plant import derived

__all__ = ["DoubleFrame", "LeverFrame", "SingleFrame", "lever_damping", "lever_inertia"]


def lever_inertia(p: Mapping[str, ca.SX]) -> ca.SX:
    """I_MG,0 = m_MG a^2 (kg m^2) from symbolic parameters."""
    return derived.inertia(p["m_MG"], p["a"])


def lever_damping(p: Mapping[str, ca.SX], convention: str) -> tuple[ca.SX, ca.SX]:
    """Return (c_rot, d_rot) from symbolic parameters and the damping convention."""
    I = lever_inertia(p)
    c_rot = derived.rotational_stiffness(p["C_rot"], p["c_rot0"])
    d_rot = derived.rotational_damping(p["D"], c_rot, I, convention)
    return c_rot, d_rot


class LeverFrame(Protocol):
    """A frame coupling n lever magnets."""

    n_magnets: int

    def matrices(
        self, p: Mapping[str, ca.SX], convention: str
    ) -> tuple[ca.SX, ca.SX, ca.SX]:
        """Return the symbolic (M, K, D_m) matrices, n x n."""
        ...


class SingleFrame:
    """One quarter model fixed to the moved joint, (3.3)."""

    n_magnets = 1

    def matrices(self, p, convention):
        """M = I_MG,0, K = c_rot, D_m = d_rot (1 x 1)."""
        c_rot, d_rot = lever_damping(p, convention)
        return lever_inertia(p), c_rot, d_rot


class DoubleFrame:
    """Two mirrored quarter models with relative stiffness and damping, (3.4)/(3.5)."""

    n_magnets = 2

    def matrices(self, p, convention):
        """Matrices of (3.4)/(3.5); c_x, d_x are the effective (packed) values."""
        c_rot, d_rot = lever_damping(p, convention)
        I = lever_inertia(p)
        b2 = p["b"] ** 2

        def coupling(sym, asym):
            return ca.vertcat(
                ca.horzcat(sym / 2 + b2 * asym, sym / 2 - b2 * asym),
                ca.horzcat(sym / 2 - b2 * asym, sym / 2 + b2 * asym),
            )

        M = ca.diag(ca.vertcat(I, I))
        return M, coupling(c_rot, p["c_x"]), coupling(d_rot, p["d_x"])
