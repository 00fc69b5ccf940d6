"""Contact sweeps of the four-magnet frame (plant/frame/sweeps.py): contact status against
mu and e_z (thesis Fig. 5.1, Table 5.2)."""

from __future__ import annotations

import pytest

from plant.frame.model import frame_model
from plant.frame.sweeps import contact_sweep
from tests.frame._frame_cases import P


@pytest.fixture(scope="module")
def contact_rows():
    m = frame_model("original", P.replace(friction_law="linear"))
    return contact_sweep(m, P.replace(friction_law="linear"), [0.08, 0.14, 0.20, 0.26, 0.32],
                         [0.0, 0.47e-3, 0.8e-3])


def _row(rows, mu, ez):
    return next(r for r in rows if abs(r["mu_G"] - mu) < 1e-9 and abs(r["e_z"] - ez) < 1e-12)


def test_contact_status_vs_mu_and_ez(contact_rows):
    # Thesis Fig. 5.1/Table 5.2, e_z = 0.47 mm: six contacts per side at small mu, inward
    # endpieces open in the transition mu = 0.16-0.22 (here A2 opens at 0.14-0.20,
    # B2 near 0.26), four at the top.
    assert _row(contact_rows, 0.08, 0.47e-3)["n_closed_left"] == 6
    hi = _row(contact_rows, 0.32, 0.47e-3)
    assert "A2" not in hi["closed"] and hi["n_closed_left"] <= 5
    assert set(hi["closed"]) >= {"A1", "AZG", "B1", "BZG"}
    # e_z = 0.8 mm: four contacts per side, one endpiece per magnet plus jZG (Table 5.2
    # orange: j1 and jZG). At mu = 0.08 this model rests on j2 + jZG (tilt bistability,
    # plant/frame/NOTES.md); from mu = 0.20 on it is j1 + jZG as in the thesis.
    assert _row(contact_rows, 0.08, 0.8e-3)["n_closed_left"] == 4
    assert {"AZG", "BZG"} <= set(_row(contact_rows, 0.08, 0.8e-3)["closed"])
    assert set(c for c in _row(contact_rows, 0.26, 0.8e-3)["closed"] if c[0] in "AB") == {
        "A1", "AZG", "B1", "BZG"}
    # no welding: everything closed at every mu
    assert all(_row(contact_rows, mu, 0.0)["n_closed_left"] == 6
               for mu in (0.08, 0.20, 0.32))
    # Fig. 5.1(b): the normal force of one side falls as mu rises (e_z = 0.47 mm)
    fn = [_row(contact_rows, mu, 0.47e-3)["F_N_L"] for mu in (0.08, 0.20, 0.32)]
    assert fn[0] > fn[1] > fn[2]
    # and is smaller with the larger welding (weaker attraction)
    assert _row(contact_rows, 0.08, 0.8e-3)["F_N_L"] < fn[0]
