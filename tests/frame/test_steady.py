"""Steady states of the four-magnet frame (plant/frame/steady.py): force and power
balances, and the contact output (thesis 5.1)."""

from __future__ import annotations

import pytest

from plant.frame.geometry import CONTACT_POINTS
from plant.frame.steady import contacts
from tests.frame._frame_cases import P, op_at


def test_steady_state_force_and_power_balance(models):
    op = op_at(models, "original", 20)
    o = op.outputs
    # x: all friction goes through the two stops (frame at rest)
    assert o["F_B"] == pytest.approx(o["F_R"], rel=1e-8)
    assert o["F_B_A"] == pytest.approx(o["F_B_C"], rel=1e-6)  # left/right symmetric
    # z: contact normal forces carry attraction, cylinders (Table 5.1: 3000 N) and weight
    F_Az = sum(o[f"F_Az_{j}{k}"] for j in "ABCD" for k in "12")
    mass = _frame_mass(models["original"])
    assert o["F_N_total"] == pytest.approx(F_Az + 4 * P.F_cyl + mass * P.g, rel=1e-8)
    # electrical steady state: source power = resistor losses; each loop carries u/R_el
    assert o["P_el_src"] + o["P_el_R"] == pytest.approx(0.0, abs=1e-6 * o["P_el_src"])
    assert o["i_AD"] == pytest.approx(P.u_src / P.R_el, rel=1e-9)
    # friction power = brake-force power at rest
    assert -o["P_mech_R"] == pytest.approx(o["P_mech_B"], rel=1e-8)


def _frame_mass(model):
    from plant.frame.assembly import assemble_frame

    fp = model.info.frame_preset
    return assemble_frame(fp.geometry, fp.sections).total_mass


def test_contacts_output(models):
    c = contacts(op_at(models, "original", 20))
    assert list(c) == list(CONTACT_POINTS)
    assert all(set(d) >= {"closed", "F_N"} for d in c.values())
    assert not c["A2"]["closed"] and c["A2"]["F_N"] < 10.0
    assert c["A1"]["closed"] and c["A1"]["F_N"] > 1000.0
