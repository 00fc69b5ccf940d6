"""The instantaneous power balances of the lever models, written out independently of
plant/energy.py (a test oracle): per subsystem the power terms that must add up to zero
at any state, (4.21)-(4.34)."""

from __future__ import annotations

from collections.abc import Mapping

BALANCES = {
    "mechanical": (["P_mech_B", "P_mech_R", "P_mech_diss", "P_mech_ls", "P_mech_kin",
                    "P_mech_pot"], []),
    "magnetic": (["P_mag_fe", "P_mag_ls", "P_mag_eddy"], ["P_el_coil", "P_mech_ls"]),
    "electrical": (["P_el_src", "P_el_R", "P_el_coil"], []),
}
"""Subsystem -> (terms added, terms subtracted)."""


def assert_balances_hold(y: Mapping[str, float], rel: float = 1e-9) -> None:
    """Each balance of :data:`BALANCES` closes to ``rel`` of its largest term in the
    outputs ``y`` (name -> W)."""
    for name, (plus, minus) in BALANCES.items():
        total = sum(y[n] for n in plus) - sum(y[n] for n in minus)
        scale = max(abs(y[n]) for n in plus + minus)
        assert abs(total) <= rel * scale, f"{name} balance: {total:.3e} W of {scale:.3e} W"
