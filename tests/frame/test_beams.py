"""Beam element: symmetry, rigid-body modes, textbook deflection and frequencies."""

import numpy as np
import pytest
import scipy.linalg as sla

from plant.frame.beams import element_matrices, local_mass, local_stiffness, rotation_matrix
from plant.frame.geometry import Section, rectangular_section

SEC = rectangular_section(0.04, 0.06)


def _chain(n_el: int, length: float, direction: np.ndarray, sec: Section = SEC):
    d = direction / np.linalg.norm(direction)
    pts = [d * length * k / n_el for k in range(n_el + 1)]
    n = 6 * (n_el + 1)
    K, M = np.zeros((n, n)), np.zeros((n, n))
    for e in range(n_el):
        ke, me = element_matrices(pts[e], pts[e + 1], sec)
        idx = np.r_[6 * e:6 * e + 12]
        K[np.ix_(idx, idx)] += ke
        M[np.ix_(idx, idx)] += me
    return K, M, pts


def test_symmetry_and_six_rigid_body_modes():
    ke, me = element_matrices(np.array([0.1, -0.2, 0.3]), np.array([0.6, 0.4, 0.1]), SEC)
    assert np.allclose(ke, ke.T) and np.allclose(me, me.T)
    w = np.linalg.eigvalsh(ke)
    assert np.sum(np.abs(w) < 1e-6 * w.max()) == 6
    assert np.all(np.linalg.eigvalsh(me) > 0)
    # rigid rotation about an arbitrary axis: zero strain energy
    p1, p2 = np.array([0.1, -0.2, 0.3]), np.array([0.6, 0.4, 0.1])
    th = np.array([0.3, -0.7, 0.2])
    u = np.r_[np.cross(th, p1), th, np.cross(th, p2), th]
    assert abs(u @ ke @ u) < 1e-9 * np.abs(ke).max()


def test_element_mass_equals_rho_A_L():
    _, me = element_matrices(np.zeros(3), np.array([0.0, 0.0, 1.3]), SEC)
    e = np.tile([0.0, 1.0, 0.0, 0.0, 0.0, 0.0], 2)
    assert np.isclose(e @ me @ e, SEC.rho * SEC.A * 1.3)


@pytest.mark.parametrize("direction", [[1, 0, 0], [0, 1, 0], [1, 1, 0.5]])
def test_cantilever_tip_deflection(direction):
    L, P = 1.2, 1000.0
    K, _, pts = _chain(4, L, np.array(direction, float))
    R = rotation_matrix(pts[0], pts[-1])
    free = np.arange(6, K.shape[0])
    for axis, inertia in ((1, SEC.Iz), (2, SEC.Iy)):
        f = np.zeros(K.shape[0])
        f[-6:-3] = P * R[axis]  # load along local y (or z)
        u = np.zeros(K.shape[0])
        u[free] = np.linalg.solve(K[np.ix_(free, free)], f[free])
        tip = R @ u[-6:-3]
        assert tip[axis] == pytest.approx(P * L**3 / (3 * SEC.E * inertia), rel=1e-9)


def test_clamped_and_free_free_bending_frequencies():
    L = 1.5
    K, M, _ = _chain(12, L, np.array([1.0, 0.0, 0.0]))
    c = np.sqrt(SEC.E * SEC.Iz / (SEC.rho * SEC.A * L**4))
    free = np.arange(6, K.shape[0])
    w2 = sla.eigh(K[np.ix_(free, free)], M[np.ix_(free, free)], eigvals_only=True)
    w = np.sqrt(w2)
    # Iz < Iy (width 0.04 < height 0.06): lowest bending in local x-y plane
    assert w[0] == pytest.approx(1.875104**2 * c, rel=0.01)
    w2 = sla.eigh(K, M, eigvals_only=True)
    w = np.sqrt(np.clip(w2, 0.0, None))
    assert np.all(w[:6] < 1e-3 * w[6])
    assert w[6] == pytest.approx(4.730041**2 * c, rel=0.01)


def test_bad_length_raises():
    with pytest.raises(ValueError, match="length"):
        local_stiffness(0.0, SEC)
    with pytest.raises(ValueError, match="length"):
        local_mass(-1.0, SEC)
    with pytest.raises(ValueError, match="coincide"):
        rotation_matrix(np.zeros(3), np.zeros(3))
