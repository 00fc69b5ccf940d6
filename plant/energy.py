"""Energy balance (4.21)-(4.34) over one period of a converged limit cycle.

Every power term is an output of the one symbolic model (:func:`plant.lever.
_power_outputs`, names ``P_<subsystem>_<term>``); here they are integrated over one
period as CVODES quadratures (with error control) along the converged orbit, giving
``E_<subsystem>_<term>`` in J per period.

Sign convention (the model's): every term is the energy *into* the subsystem its
prefix names (mech, mag, el); a loss is negative. With the corrections of docs/model_notes.md
((4.23) without alpha'' and with the minus sign of dissipation, (4.24) following the
-l F_A,y moment of (3.3), (4.29) including 1/2 phi^2 dR_ls/dt) the subsystem balances
are identities of the model at every instant:

- mechanical (4.21)/(4.22)-(4.25): E_mech_B + E_mech_R + E_mech_diss + E_mech_ls
  + dE_kin + dE_pot = 0 (E_mech_kin = -dE_kin, E_mech_pot = -dE_pot are the storage
  terms, zero over a period),
- magnetic (4.26)-(4.30): -E_mech_ls - E_el_coil + E_mag_eddy + E_mag_fe + E_mag_ls = 0
  (what the mechanical and electrical subsystems give off enters the magnetic one;
  E_mag_fe, E_mag_ls are the storage terms of the iron and air-gap field energy),
- electrical (4.31)-(4.33): E_el_src + E_el_R + E_el_coil = 0,
- total (4.34): E_mech_B + E_el_src + E_mech_R + E_mech_diss + E_mag_eddy + E_el_R
  + storage = 0.

The residual of each balance over one period is reported *without* its storage terms
(they vanish on a closed orbit), so it measures both the orbit's closure and the
quadrature; it must be below 1e-6 of the largest term.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from plant.errors import ModelError
from plant.limit_cycle import LimitCycle
from plant.params import BrakeParams
from plant.simulate import Simulator
from plant.symbolic import SymbolicModel

__all__ = ["BALANCES", "STORAGE_TERMS", "EnergyBalance", "energy_balance", "power_balances"]

BALANCES: dict[str, dict[str, float]] = {
    "mechanical": {"E_mech_B": 1, "E_mech_R": 1, "E_mech_diss": 1, "E_mech_ls": 1},
    "magnetic": {"E_mech_ls": -1, "E_el_coil": -1, "E_mag_eddy": 1},
    "electrical": {"E_el_src": 1, "E_el_R": 1, "E_el_coil": 1},
    "total": {"E_mech_B": 1, "E_mech_R": 1, "E_mech_diss": 1, "E_mag_eddy": 1,
              "E_el_src": 1, "E_el_R": 1},
}
"""Flux terms (with their sign) of each balance over one period."""

STORAGE_TERMS: dict[str, tuple[str, ...]] = {
    "mechanical": ("E_mech_kin", "E_mech_pot"),
    "magnetic": ("E_mag_fe", "E_mag_ls"),
    "electrical": (),
    "total": ("E_mech_kin", "E_mech_pot", "E_mag_fe", "E_mag_ls"),
}
"""Storage terms (changes of stored energy) of each balance; zero over a period."""


@dataclass(frozen=True)
class EnergyBalance:
    """Energies per period of the limit cycle.

    Attributes
    ----------
    terms : dict of str to float
        ``E_<subsystem>_<term>`` (J per period), positive into the subsystem named.
    balances : dict of str to float
        Residual (J) of each balance over one period without storage terms.
    period : float
        Period (s).
    model_name : str
        The model.
    """

    terms: dict[str, float]
    balances: dict[str, float]
    period: float
    model_name: str

    @property
    def largest(self) -> float:
        """Largest absolute flux term (J)."""
        names = {n for b in BALANCES.values() for n in b}
        return max(abs(self.terms[n]) for n in names)

    def relative_residuals(self) -> dict[str, float]:
        """Balance residuals relative to the largest term."""
        return {k: abs(v) / self.largest for k, v in self.balances.items()}

    def inputs(self) -> dict[str, float]:
        """Terms of the total balance that feed energy in (positive)."""
        return {n: self.terms[n] for n in BALANCES["total"] if self.terms[n] > 0}

    def losses(self) -> dict[str, float]:
        """Terms of the total balance that take energy out (negative)."""
        return {n: self.terms[n] for n in BALANCES["total"] if self.terms[n] < 0}

    def summary(self) -> dict:
        """The stable JSON of ``mtbctl energy``."""
        return {"model": self.model_name, "period_s": self.period, "terms": dict(self.terms),
                "balances": dict(self.balances),
                "relative_residuals": self.relative_residuals()}


def _balances(terms: dict[str, float]) -> dict[str, float]:
    return {name: float(sum(sign * terms[t] for t, sign in b.items()))
            for name, b in BALANCES.items()}


def energy_balance(model: SymbolicModel, params: BrakeParams, lc: LimitCycle, *,
                   rtol: float = 1e-11, atol: float = 1e-13) -> EnergyBalance:
    """Integrate every power output over one period of ``lc``.

    Parameters
    ----------
    model, params : SymbolicModel, BrakeParams
        The system the limit cycle belongs to.
    lc : LimitCycle
        A converged orbit (:func:`plant.limit_cycle.find_limit_cycle`).
    rtol, atol : float
        Tolerances of states and quadratures (error control includes the quadratures).

    Returns
    -------
    EnergyBalance
    """
    if lc.model_name != model.name:
        raise ModelError(f"limit cycle of model {lc.model_name!r} given for {model.name!r}")
    names = [n for n in model.output_names if n.startswith("P_")]
    if not names:
        raise ModelError(f"model {model.name!r} has no power outputs P_*")
    sim = Simulator(model, params, rtol=rtol, atol=atol)
    sim.u_hold = lc.u.copy()
    idx = model.output_index(names)
    quad = ca.vertcat(*[model.y[i] for i in idx])
    F = sim.integrator(quad=quad, opts={"quad_err_con": True})
    r = F(x0=lc.x0, p=sim.dae.pack_q(0.0, lc.period, sim.u_hold, sim.p))
    E = r["qf"].full().ravel()
    terms = {"E_" + n[2:]: float(e) for n, e in zip(names, E)}
    return EnergyBalance(terms=terms, balances=_balances(terms), period=lc.period,
                         model_name=model.name)


def power_balances(model: SymbolicModel, t: np.ndarray, y: np.ndarray) -> dict[str, np.ndarray]:
    """Instantaneous balances (W) with storage terms from an output history ``y``
    (e.g. :attr:`plant.simulate.SimResult.y`); identically zero for a correct model."""
    col = {n: y[:, i] for i, n in enumerate(model.output_names)}
    out: dict[str, np.ndarray] = {}
    for name, b in BALANCES.items():
        s = np.zeros(y.shape[0])
        s = s + sum(sign * col["P_" + k[2:]] for k, sign in b.items())
        s = s + sum(col["P_" + k[2:]] for k in STORAGE_TERMS[name])
        out[name] = s
    return out
