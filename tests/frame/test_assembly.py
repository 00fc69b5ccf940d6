"""Frame assembly: rigid-body modes, masses, point maps, caching."""

import numpy as np
import pytest
import scipy.linalg as sla

from plant.frame.assembly import assemble_frame, massless_condensation, rigid_body_modes
from plant.frame.presets import PRESETS

P = PRESETS["thesis-ch5"]


@pytest.fixture(scope="module")
def model():
    return assemble_frame(P.geometry, P.sections)


def test_free_frame_has_six_rigid_body_modes(model):
    K, M = np.asarray(model.K), np.asarray(model.M)
    T = massless_condensation(K, M)
    w2 = sla.eigh(T.T @ K @ T, T.T @ M @ T, eigvals_only=True)
    f = np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi)
    assert np.all(f[:6] < 0.05)
    assert f[6] > 1.0
    R = rigid_body_modes(model)
    assert np.abs(K @ R).max() < 1e-6 * np.abs(K).max()


def test_total_mass_and_magnet_masses(model):
    g, s = P.geometry, P.sections
    beam_len = 2 * abs(g.magnet_centre_x("A"))
    rods = 2 * 2 * g.rail_y * s.rod.mass_per_length
    beams = 2 * beam_len * s.beam.mass_per_length
    assert model.total_mass == pytest.approx(4 * g.magnet_mass + rods + beams, rel=1e-9)


def test_point_map_rigid_rotation(model):
    theta = np.array([0.01, -0.02, 0.03])
    R = rigid_body_modes(model)
    q = R[:, 3:6] @ theta
    for name in ("A1", "C2", "DZG", "stop_A", "cyl_B", "beam_L_mid", "rod_rear_mid"):
        node, off = model.points[name]
        r = model.node_xyz[node] + off
        u = model.point_map(name) @ q
        assert np.allclose(u[:3], np.cross(theta, r))
        assert np.allclose(u[3:], theta)
    assert np.allclose(model.point_map("A1")[:3, :] @ q,
                       model.direction_map("A1", np.eye(3)[0]) @ q * np.eye(3)[0]
                       + model.direction_map("A1", "y") @ q * np.eye(3)[1]
                       + model.direction_map("A1", "z") @ q * np.eye(3)[2])


def test_named_points_at_documented_positions(model):
    g = P.geometry
    node, off = model.points["AZG"]
    pos = model.node_xyz[node] + off
    x1 = g.contact_x("A")["1"]
    assert pos == pytest.approx([x1 - g.e_x, g.rail_y, 0.0])
    node, off = model.points["stop_C"]
    pos = model.node_xyz[node] + off
    assert pos == pytest.approx([g.x_outer, -(g.rail_y - g.stop_lever), g.stop_height])
    for side, y in (("L", g.rail_y), ("R", -g.rail_y)):
        node, off = model.points[f"beam_{side}_mid"]
        assert model.node_xyz[node] + off == pytest.approx([0.0, y, g.beam_height])
        assert np.allclose(off, 0.0)  # a node of the beam, no lever arm
    assert len(model.dof_names) == model.n_dof and "A_c.uy" in model.dof_names


def test_assembly_is_cached_and_read_only(model):
    assert assemble_frame(P.geometry, P.sections) is model
    with pytest.raises(ValueError):
        model.K[0, 0] = 1.0


def test_unknown_point_raises(model):
    with pytest.raises(KeyError, match="unknown point"):
        model.point_map("E1")
    with pytest.raises(ValueError, match="direction"):
        model.direction_map("A1", "w")
