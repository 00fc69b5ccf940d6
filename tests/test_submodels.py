"""Friction, magnetic and electrical submodels against their defining equations."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from plant import magnetic
from plant.electrical import NETLISTS, Netlist, netlist_by_name
from plant.errors import ModelError
from plant.friction import MU_FIT_LEVELS, mu_fit, mu_fit_slope, mu_linear, speed_magnitude
from plant.units import kmh_to_ms


def test_mu_fit_table_2_2_values():
    """(2.3) with Table 2.2: mean mu at 0 km/h = 1/(0.08*10 + 2) = 0.357, at 100 km/h 0.1."""
    assert mu_fit(0.0, "mean") == pytest.approx(1 / 2.8)
    assert mu_fit(kmh_to_ms(100.0), "mean") == pytest.approx(1 / (0.08 * 110 + 2))
    assert mu_fit(0.0, "high") == pytest.approx(1.2 / 2.8)
    assert mu_fit(0.0, "low") == pytest.approx(0.833 / 2.8)
    assert set(MU_FIT_LEVELS) == {"high", "mean", "low"}


@pytest.mark.parametrize("level", ["high", "mean", "low"])
@pytest.mark.parametrize("v", [0.5, 2.0, 10.0, 25.0])
def test_mu_fit_slope_is_exact_derivative(level, v):
    h = 1e-6
    fd = (mu_fit(v + h, level) - mu_fit(v - h, level)) / (2 * h)
    assert mu_fit_slope(v, level) == pytest.approx(fd, rel=1e-7)
    assert mu_fit_slope(v, level) < 0


def test_mu_fit_near_table_4_1():
    """At 2 m/s the mean fit gives mu ~ 0.30 and k_mu ~ -0.025 s/m (Table 4.1: 0.3, -0.02)."""
    assert mu_fit(2.0) == pytest.approx(0.296, abs=2e-3)
    assert mu_fit_slope(2.0) == pytest.approx(-0.0253, abs=1e-3)


def test_linear_law_and_speed_magnitude():
    assert mu_linear(2.5, 0.3, -0.02, 2.0) == pytest.approx(0.29)
    assert speed_magnitude(3.0, 4.0) == pytest.approx(5.0)
    assert speed_magnitude(0.0, 0.0, 0.1) == pytest.approx(0.1)
    with pytest.raises(ModelError, match="friction level 'medium'"):
        mu_fit(1.0, "medium")


def test_forces_are_coenergy_derivatives():
    """(3.13)/(3.14): F_A = d/dq of phi^2 s(y, z) / (2 mu0 A) at constant flux."""
    pars = {"a_hyp": 0.0021, "b_hyp": 0.01, "a0": -0.002}
    mu0, A, phi = 1.2566e-6, 0.003, 0.006
    y, z = ca.SX.sym("y"), ca.SX.sym("z")
    W = magnetic.coenergy(phi, magnetic.air_gap(y, z, **pars), mu0, A)
    dWdy = ca.Function("d", [y, z], [ca.jacobian(W, y), ca.jacobian(W, z)])
    for yv in (-0.004, 0.0, 0.002, 0.01):
        fy, fz = (float(v) for v in dWdy(yv, 0.0))
        assert magnetic.force_y(phi, yv, mu0, A, 0.0021, 0.01) == pytest.approx(fy, abs=1e-9)
        assert magnetic.force_z(phi, mu0, A) == pytest.approx(fz)
    # Centred gap: s(0, 0) = a_hyp + a0 = 0.1 mm (docs/model_notes.md).
    assert magnetic.air_gap(0.0, 0.0, **pars) == pytest.approx(1e-4)


def _solve_circuit(netlist: Netlist, u, R_el, N, G, circuits):
    """Reference: solve Kirchhoff + Ampere as one linear system in (i_k, dphi_c/dt)."""
    n_loops = len(netlist.loops)
    flat = [(m, c) for m in range(len(circuits)) for c in range(len(circuits[m]))]
    n = n_loops + len(flat)
    M = np.zeros((n, n))
    rhs = np.zeros(n)
    for k, loop in enumerate(netlist.loops):
        scale = len(loop.coils)
        M[k, k] = scale * R_el
        rhs[k] = scale * u
        for j, (m, _c) in enumerate(flat):
            if m in loop.coils:
                M[k, n_loops + j] = N
    for j, (m, c) in enumerate(flat):
        row = n_loops + j
        phi, R_m = circuits[m][c]
        M[row, netlist.loop_of(m)] = N
        M[row, n_loops + j] = -G
        rhs[row] = R_m * phi
    return np.linalg.solve(M, rhs)[:n_loops]


@pytest.mark.parametrize("name", list(NETLISTS))
@pytest.mark.parametrize("circuits_per_magnet", [1, 2])
def test_loop_current_elimination_is_exact(name, circuits_per_magnet):
    net = netlist_by_name(name)
    rng = np.random.default_rng(3)
    circuits = [
        [(rng.uniform(1e-3, 8e-3), rng.uniform(3e5, 6e5)) for _ in range(circuits_per_magnet)]
        for _ in range(net.n_magnets)
    ]
    got = net.loop_currents(100.0, 10.0, 300.0, 3000.0, circuits)
    want = _solve_circuit(net, 100.0, 10.0, 300.0, 3000.0, circuits)
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_netlist_validation():
    with pytest.raises(ModelError, match="expected each of 0..3 exactly once"):
        netlist_by_name("series").validate(4)
    with pytest.raises(ModelError, match="netlist 'x' is unknown"):
        netlist_by_name("x")
