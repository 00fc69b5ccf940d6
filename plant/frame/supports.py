"""Linear spring supports representing the braking state (for tuning and mode studies).

In phase 2 the contacts, stops and magnetic forces become nonlinear force elements; here
they are linear springs on the named points of :class:`~plant.frame.assembly.FrameModel`:

- vertical contact springs at j1, j2, jZG (all contacts closed, e_z = 0);
- lateral magnetic centring at the endpieces j1, j2 (each endpiece is one magnetic circuit
  (3.15)); its stiffness follows from the air-gap model (3.11), see
  :func:`magnetic_centring_stiffness`;
- longitudinal stops at A and C closed; lateral stops optional (they have clearance, 1.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plant.frame._validate import check_range
from plant.frame.assembly import FrameModel
from plant.frame.geometry import MAGNETS

__all__ = ["BrakingSupports", "magnetic_centring_stiffness", "support_stiffness"]


def magnetic_centring_stiffness(
    n_turns: float = 300.0,
    current: float = 12.0,
    r_m0: float = 380000.0,
    a_hyp: float = 0.0021,
    b_hyp: float = 0.01,
    a0: float = -0.002,
    z: float = 0.0,
    mu0: float = 1.2566e-6,
    area: float = 0.0036,
) -> float:
    """Lateral centring stiffness of one endpiece circuit at y = 0 (N/m).

    ``k = φ²/(2μ0A)·∂²s/∂y²|_{y=0}`` with ``s = a_hyp·√(b_hyp² + y²)/b_hyp + 2z + a0``
    (3.11), so ``∂²s/∂y²|₀ = a_hyp/b_hyp²``, and ``φ`` from ``N·i = (R_m0 + s/(μ0A))·φ``
    (3.15, static). At y = 0 the constant-flux and constant-current stiffnesses coincide
    (∂s/∂y = 0 there). Defaults: Table 5.1 (N = 300, i = u/R = 120 V/10 Ω, R_m0, a_hyp,
    b_hyp, a_hyp,0, μ0, A); ``z`` is the vertical gap (m), 0 with the contact closed.

    Returns
    -------
    float
        Stiffness (N/m); ≈ 1.86e5 N/m for the defaults.
    """
    own = "magnetic_centring_stiffness"
    for name, v in (("n_turns", n_turns), ("current", current), ("r_m0", r_m0),
                    ("a_hyp", a_hyp), ("b_hyp", b_hyp), ("mu0", mu0), ("area", area)):
        check_range(own, name, v, 0.0, 1e12)
    check_range(own, "z", z, 0.0, 0.1, lo_open=False)
    s0 = a_hyp + 2.0 * z + a0
    if not s0 > 0.0:
        raise ValueError(f"{own}: effective air gap s(0) = {s0!r} m must be > 0 (check a0, z)")
    phi = n_turns * current / (r_m0 + s0 / (mu0 * area))
    return phi**2 / (2.0 * mu0 * area) * a_hyp / b_hyp**2


@dataclass(frozen=True)
class BrakingSupports:
    """Spring supports of the braking state.

    Attributes
    ----------
    k_contact : float
        Vertical stiffness of each closed magnet–rail contact (N/m), (0, 1e11]. Default
        2e8 (assumed: a pole shoe on the rail head).
    k_centring : float
        Lateral magnetic centring stiffness per endpiece (N/m), [0, 1e10]. Default from
        :func:`magnetic_centring_stiffness` with Table 5.1 (≈ 1.86e5). 0 = magnets off.
    k_stop_x : float
        Longitudinal stiffness of each closed stop (N/m), (0, 1e11]. Default 5e7 (assumed).
    k_stop_y : float
        Lateral stop stiffness (N/m), [0, 1e11]; 0 = lateral clearance open (default).
    contacts : tuple of str
        Which contact points are closed (suffixes of ``1``, ``2``, ``ZG``).
    """

    k_contact: float = 2e8
    k_centring: float = magnetic_centring_stiffness()
    k_stop_x: float = 5e7
    k_stop_y: float = 0.0
    contacts: tuple[str, ...] = ("1", "2", "ZG")

    def __post_init__(self) -> None:
        own = "BrakingSupports"
        check_range(own, "k_contact", self.k_contact, 0.0, 1e11)
        check_range(own, "k_centring", self.k_centring, 0.0, 1e10, lo_open=False)
        check_range(own, "k_stop_x", self.k_stop_x, 0.0, 1e11)
        check_range(own, "k_stop_y", self.k_stop_y, 0.0, 1e11, lo_open=False)
        bad = [c for c in self.contacts if c not in ("1", "2", "ZG")]
        if bad or not self.contacts:
            raise ValueError(
                f"{own}.contacts = {self.contacts!r} must be a non-empty subset of "
                "('1', '2', 'ZG')"
            )

    def springs(self) -> list[tuple[str, str, float]]:
        """List of ``(point, direction, stiffness)`` springs to ground."""
        out: list[tuple[str, str, float]] = []
        for j in MAGNETS:
            for c in self.contacts:
                out.append((f"{j}{c}", "z", self.k_contact))
            if self.k_centring > 0.0:
                for c in ("1", "2"):
                    out.append((f"{j}{c}", "y", self.k_centring))
        for stop in ("stop_A", "stop_C"):
            out.append((stop, "x", self.k_stop_x))
            if self.k_stop_y > 0.0:
                out.append((stop, "y", self.k_stop_y))
        return out


def support_stiffness(model: FrameModel, springs: list[tuple[str, str, float]]) -> np.ndarray:
    """Stiffness matrix (n_dof × n_dof) of grounded point springs.

    Parameters
    ----------
    model : FrameModel
        Assembled frame.
    springs : list of (str, str, float)
        ``(point, direction, stiffness N/m)`` as returned by
        :meth:`BrakingSupports.springs`.
    """
    Ks = np.zeros((model.n_dof, model.n_dof))
    for point, direction, k in springs:
        check_range("support_stiffness", f"k[{point}.{direction}]", k, 0.0, 1e12, lo_open=False)
        r = model.direction_map(point, direction)
        Ks += k * np.outer(r, r)
    return Ks
