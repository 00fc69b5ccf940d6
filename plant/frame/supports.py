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
from typing import TYPE_CHECKING

import numpy as np

from plant import magnetic
from plant.frame._validate import check_range
from plant.frame.assembly import FrameModel
from plant.frame.geometry import MAGNETS

if TYPE_CHECKING:
    from plant.params import BrakeParams

__all__ = ["BrakingSupports", "magnetic_centring_stiffness", "support_stiffness"]

#: Parameter preset whose magnetics the supports use when no parameters are given.
DEFAULT_PARAMS_PRESET = "thesis-ch5"


def _default_params() -> BrakeParams:
    from plant.presets import preset

    return preset(DEFAULT_PARAMS_PRESET)


def magnetic_centring_stiffness(params: BrakeParams | None = None, z: float = 0.0) -> float:
    """Lateral centring stiffness of one endpiece circuit at y = 0 (N/m).

    ``k = φ²/(2μ0A)·∂²s/∂y²|_{y=0}`` with ``s = a_hyp·√(b_hyp² + y²)/b_hyp + 2(z0 + z)
    + a_hyp,0`` (3.11), so ``∂²s/∂y²|₀ = a_hyp/b_hyp²``, and ``φ`` from
    ``N·i = (R_m0 + s/(μ0A))·φ`` with ``i = u_src/R_el`` (3.15, static). At y = 0 the
    constant-flux and constant-current stiffnesses coincide (∂s/∂y = 0 there).

    Parameters
    ----------
    params : BrakeParams, optional
        Parameters whose magnetic and electric fields are used (``N, u_src, R_el, R_m0,
        a_hyp, b_hyp, a_hyp0, z0, mu0, A``); default preset ``thesis-ch5`` (Table 5.1),
        read at call time, so overrides of any of these fields change the result.
    z : float
        Additional vertical gap of the endpiece (m), [0, 0.1]; 0 with the contact closed.

    Returns
    -------
    float
        Stiffness (N/m); ≈ 1.86e5 N/m for Table 5.1.
    """
    p = _default_params() if params is None else params
    own = "magnetic_centring_stiffness"
    check_range(own, "z", z, 0.0, 0.1, lo_open=False)
    for name in ("N", "u_src", "R_el", "R_m0", "a_hyp", "b_hyp", "mu0", "A"):
        check_range(own, name, float(getattr(p, name)), 0.0, 1e12)
    s0 = magnetic.air_gap(0.0, p.z0 + z, p.a_hyp, p.b_hyp, p.a_hyp0)
    if not s0 > 0.0:
        raise ValueError(
            f"{own}: effective air gap s(0) = {s0!r} m must be > 0 (check a_hyp0, z0, z)")
    phi = p.N * (p.u_src / p.R_el) / (p.R_m0 + magnetic.reluctance_gap(s0, p.mu0, p.A))
    return float(phi**2 / (2.0 * p.mu0 * p.A) * p.a_hyp / p.b_hyp**2)


@dataclass(frozen=True)
class BrakingSupports:
    """Spring supports of the braking state.

    Attributes
    ----------
    k_contact : float
        Vertical stiffness of each closed magnet–rail contact (N/m), (0, 1e11]. Default
        2e8 (assumed: a pole shoe on the rail head).
    k_centring : float or None
        Lateral magnetic centring stiffness per endpiece (N/m), [0, 1e10]. ``None``
        (default): :func:`magnetic_centring_stiffness` of the parameters passed to
        :meth:`springs` (≈ 1.86e5 with Table 5.1). 0 = magnets off.
    k_stop_x : float
        Longitudinal stiffness of each closed stop (N/m), (0, 1e11]. Default 5e7 (assumed).
    k_stop_y : float
        Lateral stop stiffness (N/m), [0, 1e11]; 0 = lateral clearance open (default).
    contacts : tuple of str
        Which contact points are closed (suffixes of ``1``, ``2``, ``ZG``).
    """

    k_contact: float = 2e8
    k_centring: float | None = None
    k_stop_x: float = 5e7
    k_stop_y: float = 0.0
    contacts: tuple[str, ...] = ("1", "2", "ZG")

    def __post_init__(self) -> None:
        own = "BrakingSupports"
        check_range(own, "k_contact", self.k_contact, 0.0, 1e11)
        if self.k_centring is not None:
            check_range(own, "k_centring", self.k_centring, 0.0, 1e10, lo_open=False)
        check_range(own, "k_stop_x", self.k_stop_x, 0.0, 1e11)
        check_range(own, "k_stop_y", self.k_stop_y, 0.0, 1e11, lo_open=False)
        bad = [c for c in self.contacts if c not in ("1", "2", "ZG")]
        if bad or not self.contacts:
            raise ValueError(
                f"{own}.contacts = {self.contacts!r} must be a non-empty subset of "
                "('1', '2', 'ZG')"
            )

    def centring(self, params: BrakeParams | None = None) -> float:
        """Centring stiffness per endpiece (N/m) for ``params`` (see ``k_centring``)."""
        if self.k_centring is not None:
            return self.k_centring
        return magnetic_centring_stiffness(params)

    def springs(self, params: BrakeParams | None = None) -> list[tuple[str, str, float]]:
        """List of ``(point, direction, stiffness)`` springs to ground.

        Parameters
        ----------
        params : BrakeParams, optional
            Parameters of the magnetic centring when ``k_centring`` is ``None`` (default
            preset ``thesis-ch5``).
        """
        kc = self.centring(params)
        out: list[tuple[str, str, float]] = []
        for j in MAGNETS:
            for c in self.contacts:
                out.append((f"{j}{c}", "z", self.k_contact))
            if kc > 0.0:
                for c in ("1", "2"):
                    out.append((f"{j}{c}", "y", kc))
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
