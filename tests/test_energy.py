"""Tests of plant.energy: the balances (4.21)-(4.34) close over one period."""

from __future__ import annotations

import numpy as np
import pytest

from plant.energy import BALANCES, STORAGE_TERMS, energy_balance, power_balances
from plant.limit_cycle import find_limit_cycle
from plant.models import get_model
from plant.params import BrakeParams


@pytest.fixture(scope="module", params=["single", "double-series"])
def balance(request):
    p = BrakeParams()
    m = get_model(request.param, p)
    lc, res = find_limit_cycle(m, p, t_end=10.0 if request.param == "single" else 8.0)
    return m, lc, res, energy_balance(m, p, lc)


def test_every_balance_closes(balance):
    """docs/model_notes.md: every subsystem balance and the total close over one period; the issue
    asks for < 1e-6 of the largest term."""
    _, _, _, eb = balance
    for name, r in eb.relative_residuals().items():
        assert r < 1e-6, (name, r)


def test_storage_terms_vanish_over_a_period(balance):
    """(4.21), (4.26): dE_kin = dE_pot = dE_mag = 0 over one period."""
    _, _, _, eb = balance
    for name in STORAGE_TERMS["total"]:
        assert abs(eb.terms[name]) < 1e-6 * eb.largest


def test_inputs_are_source_and_brake_force(balance):
    """Fig. 4.13: the voltage source and the brake-force work inject the energy."""
    _, _, _, eb = balance
    assert set(eb.inputs()) == {"E_mech_B", "E_el_src"}


def test_friction_and_resistor_dominate_losses(balance):
    """Fig. 4.13: most energy is dissipated by friction and the resistor; damper and
    eddy currents take small parts."""
    _, _, _, eb = balance
    loss = eb.losses()
    big = -(loss["E_mech_R"] + loss["E_el_R"])
    small = -(loss["E_mech_diss"] + loss["E_mag_eddy"])
    assert big > 0.95 * (big + small)
    assert small > 0


def test_energy_transfer_directions(balance):
    """Figs. 4.10-4.12: F_A,y moves mechanical work into the magnetic subsystem; the coil
    passes part of it on to the electrical subsystem."""
    _, _, _, eb = balance
    assert eb.terms["E_mech_ls"] < 0 < eb.terms["E_el_coil"]


def test_instantaneous_balances_are_identities(balance):
    """The balances hold at every instant of a transient too (model identity)."""
    m, _, res, _ = balance
    pb = power_balances(m, res.t, res.y)
    scale = np.abs(res["P_mech_B"]).max()
    for name, v in pb.items():
        assert np.abs(v).max() < 1e-9 * scale, name


def test_summary_keys(balance):
    _, _, _, eb = balance
    s = eb.summary()
    assert set(s["balances"]) == set(BALANCES)
    for key in ("E_mech_B", "E_mech_R", "E_mech_diss", "E_mech_ls", "E_mag_eddy",
                "E_el_coil", "E_el_src", "E_el_R"):
        assert key in s["terms"]
    assert s["period_s"] > 0


# Per-period energy terms (J), frequency (Hz) and amplitude (rad) on the Table 4.1 limit
# cycle. Computed with the shooting tolerance at 1e-12 and cross-checked against a
# separate 20-period direct simulation (energy terms equal to <= 1e-9, frequency to 9e-10);
# the default shooting tolerance lands within 2e-7 of them. A physics error in any
# subsystem (damping, friction slope, flux law, netlist) moves several of them by far more.
PINNED = {
    "single": {
        "frequency": 25.34706435, "amplitude": ("alpha", 0.0245364636),
        "E_mech_B": 171.8769499, "E_mech_R": -169.1323853, "E_el_src": 39.45230051,
        "E_el_R": -39.82412259, "E_mech_diss": -2.248801748, "E_mech_ls": -0.4957627737,
        "E_el_coil": 0.371822081, "E_mag_eddy": -0.1239406933,
    },
    "double-series": {
        "frequency": 25.21075984, "amplitude": ("alpha_A", 0.0322571238),
        "E_mech_B": 295.3296906, "E_mech_R": -285.7286423, "E_el_src": 79.3312067,
        "E_el_R": -80.22621197, "E_mech_diss": -7.733907612, "E_mech_ls": -1.867140665,
        "E_el_coil": 0.8950052645, "E_mag_eddy": -0.9721354011,
    },
}


def test_pinned_energy_terms_frequency_and_amplitude(balance):
    """Every per-period term of (4.21)-(4.34), the frequency and the amplitude of the
    Table 4.1 limit cycle, pinned to 1e-6 relative."""
    m, lc, _, eb = balance
    ref = PINNED[m.name]
    assert lc.frequency == pytest.approx(ref["frequency"], rel=1e-6)
    state, amp = ref["amplitude"]
    assert lc.amplitude[state] == pytest.approx(amp, rel=1e-6)
    for name, value in ref.items():
        if name.startswith("E_"):
            assert eb.terms[name] == pytest.approx(value, rel=1e-6), name
