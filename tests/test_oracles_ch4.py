"""AD linearisation of the symbolic models against the thesis' closed forms.

Oracles: (4.3)-(4.9) single magnet, (4.35) double series, (4.38) double parallel,
written independently in tests/thesis_ch4_oracle.py. Tolerance rtol 1e-8; the
two implementations share only the equations, so agreement to ~1e-12 is expected.
"""

from __future__ import annotations

import numpy as np
import pytest

from plant.linearize import linear_matrices
from plant.models import get_model
from plant.operating_point import find_steady_state
from plant.params import BrakeParams
from tests import thesis_ch4_oracle as oracle

OPERATING_POINTS = [
    {},
    {"C_rot": 0.7, "u_src": 80.0},
    {"C_rot": 1.8, "mu_G": 0.2, "k_mu": -0.035},
    {"C_rot": 2.5, "k_mu": 0.0, "v": 5.0},
    {"a": 0.12, "l": 0.3, "D": 0.05, "G": 2000.0},
    {"u_src": 120.0, "R_m0": 380_000.0, "A": 0.0036, "z0": 0.0002},
]


def _assert_matrix(actual, expected):
    scale = np.abs(expected).max()
    np.testing.assert_allclose(actual, expected, rtol=1e-8, atol=1e-12 * scale)


def _lin(name, params):
    model = get_model(name, params)
    op = find_steady_state(model, params)
    return op, linear_matrices(model, op)


@pytest.mark.parametrize("changes", OPERATING_POINTS)
def test_single_matches_4_3(changes):
    params = BrakeParams().replace(**changes)
    P = params.to_dict()
    op, lin = _lin("single", params)
    k = oracle.coefficients(P)
    np.testing.assert_allclose(op.x, [k["alpha"], 0.0, k["phi"]], rtol=1e-10, atol=1e-15)
    A, b = oracle.single_matrices(P)
    _assert_matrix(lin.A, A)
    _assert_matrix(lin.B.ravel(), b)


@pytest.mark.parametrize("changes", OPERATING_POINTS)
@pytest.mark.parametrize("series", [True, False])
def test_double_matches_4_35_and_4_38(changes, series):
    params = BrakeParams().replace(**changes)
    _, lin = _lin("double-series" if series else "double-parallel", params)
    A, b = oracle.double_matrices(params.to_dict(), series)
    _assert_matrix(lin.A, A)
    _assert_matrix(lin.B.ravel(), b)


@pytest.mark.parametrize("series", [True, False])
def test_double_with_unequal_lateral_coupling(series):
    """2 c_x b^2 != c_rot (Fig. 4.14 sweeps 0.5-2): still (4.35)/(4.38)."""
    params = BrakeParams(b=0.4, c_x=0.6 * 50_000 / (2 * 0.4**2), d_x=2.0)
    _, lin = _lin("double-series" if series else "double-parallel", params)
    A, _b = oracle.double_matrices(params.to_dict(), series, c_x=params.c_x, d_x=params.d_x)
    _assert_matrix(lin.A, A)


def test_series_coupling_is_e_equal_1_5():
    """docs/model_notes.md: the circuit-derived series model has e = N^2 / (2 G R_el) = 1.5."""
    params = BrakeParams()
    _, lin = _lin("double-series", params)
    k = oracle.coefficients(params.to_dict())
    assert k["e"] == pytest.approx(1.5)
    # Entry (phi_A, phi_B) of (4.35) is a33 e.
    assert lin.A[2, 5] == pytest.approx(k["a33"] * 1.5, rel=1e-10)


def test_table_4_1_roots():
    """Thesis 4.2 / Fig. 4.1 (docs/model_notes.md): real root near -45 1/s, pair ~26 Hz."""
    _, lin = _lin("single", BrakeParams())
    ev = np.linalg.eigvals(lin.A)
    real = ev[np.abs(ev.imag) < 1e-9].real
    pair = ev[ev.imag > 0]
    assert real.size == 1 and real[0] == pytest.approx(-45.0, abs=2.0)
    assert pair.size == 1 and pair[0].real > 0
    assert pair[0].imag / (2 * np.pi) == pytest.approx(26.0, abs=1.0)


def test_a23_negative_and_a31_positive():
    """docs/model_notes.md: a23 < 0 for Table 4.1 (ds/dalpha << 2 a mu); a31 > 0."""
    _, lin = _lin("single", BrakeParams())
    assert -lin.A[1, 2] < 0
    assert -lin.A[2, 0] > 0


def test_textbook_damping_convention_is_stable():
    """docs/model_notes.md: d_rot = 2 I omega0 D makes C_rot = 1 stable; printed does not."""
    printed = np.linalg.eigvals(_lin("single", BrakeParams())[1].A)
    textbook = np.linalg.eigvals(
        _lin("single", BrakeParams(damping_convention="textbook"))[1].A
    )
    assert printed.real.max() > 0
    assert textbook.real.max() < 0


def test_criteria_from_oracle_consistent_with_eigenvalues():
    """(4.17) < 0 exactly when the complex pair is unstable (C_rot 1 vs 2)."""
    for C_rot, unstable in ((1.0, True), (2.0, False)):
        params = BrakeParams(C_rot=C_rot)
        k = oracle.coefficients(params.to_dict())
        ev = np.linalg.eigvals(_lin("single", params)[1].A)
        assert (oracle.criterion_oscillatory(k) < 0) == unstable
        assert (ev.real.max() > 0) == unstable
        assert oracle.criterion_monotone(k) > 0
