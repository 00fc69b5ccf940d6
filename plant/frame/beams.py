"""Three-dimensional Euler–Bernoulli beam element (12 DoF, consistent mass).

Local node DoF order is ``[u, v, w, θx, θy, θz]`` for node 1 then node 2, with the
local x axis along the element, bending in the local x–y plane governed by ``E·Iz``
and in the local x–z plane by ``E·Iy``, torsion by ``G·J``. The consistent mass
matrix is the classical cubic-Hermite one (Przemieniecki, *Theory of Matrix Structural
Analysis*, 1968, §11) with torsional rotary inertia ``ρ·(Iy + Iz)``; bending rotary
inertia and shear deformation are neglected (slender members).
"""

from __future__ import annotations

import numpy as np

from plant.frame.geometry import Section

__all__ = [
    "element_matrices",
    "local_mass",
    "local_stiffness",
    "rotation_matrix",
]


def local_stiffness(length: float, sec: Section) -> np.ndarray:
    """Local 12×12 stiffness matrix of a straight Euler–Bernoulli beam.

    Parameters
    ----------
    length : float
        Element length L (m), > 0.
    sec : Section
        Section properties (E in Pa, G in Pa, A in m², Iy/Iz/J in m⁴).

    Returns
    -------
    numpy.ndarray
        12×12 symmetric stiffness matrix (N/m, N, N·m/rad).
    """
    if not length > 0.0:
        raise ValueError(f"beam length = {length!r} must be > 0 m")
    L = length
    E, G = sec.E, sec.G
    k = np.zeros((12, 12))
    ea, gj = E * sec.A / L, G * sec.J / L
    k[0, 0] = k[6, 6] = ea
    k[0, 6] = -ea
    k[3, 3] = k[9, 9] = gj
    k[3, 9] = -gj
    # bending in local x-y plane (v, θz): E Iz
    b = E * sec.Iz
    k[1, 1] = k[7, 7] = 12 * b / L**3
    k[1, 7] = -12 * b / L**3
    k[1, 5] = k[1, 11] = 6 * b / L**2
    k[5, 7] = k[7, 11] = -6 * b / L**2
    k[5, 5] = k[11, 11] = 4 * b / L
    k[5, 11] = 2 * b / L
    # bending in local x-z plane (w, θy): E Iy (rotation sign opposite)
    b = E * sec.Iy
    k[2, 2] = k[8, 8] = 12 * b / L**3
    k[2, 8] = -12 * b / L**3
    k[2, 4] = k[2, 10] = -6 * b / L**2
    k[4, 8] = k[8, 10] = 6 * b / L**2
    k[4, 4] = k[10, 10] = 4 * b / L
    k[4, 10] = 2 * b / L
    return np.triu(k) + np.triu(k, 1).T


def local_mass(length: float, sec: Section) -> np.ndarray:
    """Local 12×12 consistent mass matrix of a straight beam.

    Parameters
    ----------
    length : float
        Element length L (m), > 0.
    sec : Section
        Section properties; mass per length is ``rho·A + mass_per_length_extra`` (kg/m).

    Returns
    -------
    numpy.ndarray
        12×12 symmetric mass matrix (kg, kg·m, kg·m²).
    """
    if not length > 0.0:
        raise ValueError(f"beam length = {length!r} must be > 0 m")
    L = length
    mu = sec.mass_per_length
    m = np.zeros((12, 12))
    c = mu * L / 420.0
    m[0, 0] = m[6, 6] = 140 * c
    m[0, 6] = 70 * c
    # torsional rotary inertia: polar moment scaled with the structural share of mass
    jp = sec.rho * (sec.Iy + sec.Iz) * L
    m[3, 3] = m[9, 9] = jp / 3
    m[3, 9] = jp / 6
    # x-y plane (v, θz)
    m[1, 1] = m[7, 7] = 156 * c
    m[1, 7] = 54 * c
    m[1, 5] = 22 * L * c
    m[1, 11] = -13 * L * c
    m[5, 7] = 13 * L * c
    m[7, 11] = -22 * L * c
    m[5, 5] = m[11, 11] = 4 * L**2 * c
    m[5, 11] = -3 * L**2 * c
    # x-z plane (w, θy)
    m[2, 2] = m[8, 8] = 156 * c
    m[2, 8] = 54 * c
    m[2, 4] = -22 * L * c
    m[2, 10] = 13 * L * c
    m[4, 8] = -13 * L * c
    m[8, 10] = 22 * L * c
    m[4, 4] = m[10, 10] = 4 * L**2 * c
    m[4, 10] = -3 * L**2 * c
    return np.triu(m) + np.triu(m, 1).T


def rotation_matrix(p1: np.ndarray, p2: np.ndarray, y_ref: np.ndarray | None = None) -> np.ndarray:
    """Direction cosines of the element frame (rows: local x, y, z in global axes).

    Parameters
    ----------
    p1, p2 : numpy.ndarray
        Node positions (m), shape (3,).
    y_ref : numpy.ndarray, optional
        Vector fixing the local y axis (projected normal to the element axis). Default:
        the horizontal normal ``e_z × e_x,local`` (so for horizontal members local z is
        vertical and ``Iz`` governs horizontal bending); for vertical members global x.

    Returns
    -------
    numpy.ndarray
        3×3 orthonormal matrix ``R`` with ``u_local = R @ u_global``.
    """
    d = np.asarray(p2, float) - np.asarray(p1, float)
    L = float(np.linalg.norm(d))
    if not L > 0.0:
        raise ValueError(f"element end points coincide: p1 = {p1!r}, p2 = {p2!r}")
    ex = d / L
    if y_ref is None:
        y_ref = np.cross([0.0, 0.0, 1.0], ex)
        if np.linalg.norm(y_ref) < 1e-9:
            y_ref = np.array([1.0, 0.0, 0.0])
    y_ref = np.asarray(y_ref, float)
    ey = y_ref - (y_ref @ ex) * ex
    n = np.linalg.norm(ey)
    if n < 1e-9:
        raise ValueError(f"y_ref = {y_ref!r} is parallel to the element axis {ex!r}")
    ey /= n
    ez = np.cross(ex, ey)
    return np.vstack([ex, ey, ez])


def element_matrices(
    p1: np.ndarray, p2: np.ndarray, sec: Section, y_ref: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Global 12×12 stiffness and mass matrices of a beam between two points.

    Parameters
    ----------
    p1, p2 : numpy.ndarray
        Node positions (m).
    sec : Section
        Section properties.
    y_ref : numpy.ndarray, optional
        Orientation vector of the local y axis, see :func:`rotation_matrix`.

    Returns
    -------
    (K, M) : tuple of numpy.ndarray
        Global stiffness and mass matrices, DoFs ``[ux, uy, uz, rx, ry, rz]`` per node.
    """
    R = rotation_matrix(p1, p2, y_ref)
    T = np.kron(np.eye(4), R)
    L = float(np.linalg.norm(np.asarray(p2, float) - np.asarray(p1, float)))
    return T.T @ local_stiffness(L, sec) @ T, T.T @ local_mass(L, sec) @ T
