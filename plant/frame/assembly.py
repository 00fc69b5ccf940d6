"""Global mass/stiffness of the four-magnet frame, DoF bookkeeping and point maps.

The frame is assembled from :mod:`plant.frame.beams` elements on the geometry of
:class:`~plant.frame.geometry.FrameGeometry`:

- per magnet j ∈ {A, B, C, D} one rigid body: a node ``j_c`` at the centroid carrying the
  magnet's mass and inertia, with the stations ``j_end`` (outer end, where the track rod
  is attached), ``j1``, ``jZG`` and ``j2`` as rigid offsets of it (an elastic magnet
  ``Section`` instead gives a chain of massless segments through nodes at those
  stations);
- per side one connecting beam at ``beam_height`` from above the front magnet's centroid
  to above the rear one's, joined to both magnet bodies by rigid brackets (elastic ones
  with a ``sections.bracket`` Section);
- front and rear track rods at ``rod_height`` across the frame ends, joined to the magnet
  ends by rigid brackets; the front rod carries the stop nodes at ``±(rail_y − a)``.

Named points (all returned by :meth:`FrameModel.point_map` as a 6×n matrix mapping the
generalised coordinates to ``[ux, uy, uz, rx, ry, rz]`` of the point, small rotations):

``A1, A2, AZG, …`` contact points on the rail top (z = 0) below the endpieces and the
intermediate element; ``A_c, …`` magnet centroids; ``stop_A, stop_C`` stop contacts;
``cyl_A, …`` actuation-cylinder mounting points above j1; ``rod_front_mid``,
``rod_rear_mid``, ``beam_L_mid``, ``beam_R_mid`` for bending-moment style outputs.
Velocities follow from the same matrices (the maps are constant).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from plant.frame.beams import element_matrices
from plant.frame.geometry import MAGNETS, FrameGeometry, FrameSections, Section

__all__ = [
    "DOF_LABELS",
    "FrameModel",
    "assemble_frame",
    "massless_condensation",
    "rigid_body_modes",
    "skew",
]

#: Component names of the six DoFs of a node / point.
DOF_LABELS: tuple[str, ...] = ("ux", "uy", "uz", "rx", "ry", "rz")
_TOL = 1e-9


def skew(r: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[r]×`` with ``skew(r) @ v == r × v``."""
    x, y, z = r
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


@dataclass(frozen=True, eq=False)
class FrameModel:
    """Assembled finite-element model of the frame (read-only arrays).

    Attributes
    ----------
    geometry : FrameGeometry
        Geometry it was built from.
    sections : FrameSections
        Sections it was built from.
    node_names : tuple of str
        Node names, index order.
    node_xyz : numpy.ndarray
        Node positions (m), shape (n_nodes, 3).
    K, M : numpy.ndarray
        Global stiffness (SI) and mass matrices, shape (n_dof, n_dof), with
        ``n_dof = 6·n_nodes`` ordered node-major as in :data:`DOF_LABELS`.
    K_members : dict of str to numpy.ndarray
        Stiffness contribution of each member group (``beam``, ``rod``, ``magnet``,
        ``bracket``) for energy shares and Design-1 style scaling.
    points : dict of str to tuple(int, numpy.ndarray)
        Named points: (node index, offset from the node in m).
    magnet_nodes : dict of str to int
        Centroid node index of each magnet.
    """

    geometry: FrameGeometry
    sections: FrameSections
    node_names: tuple[str, ...]
    node_xyz: np.ndarray
    K: np.ndarray
    M: np.ndarray
    K_members: dict[str, np.ndarray]
    points: dict[str, tuple[int, np.ndarray]]
    magnet_nodes: dict[str, int]

    @property
    def n_dof(self) -> int:
        """Number of physical DoFs (6 per node)."""
        return 6 * len(self.node_names)

    @property
    def dof_names(self) -> tuple[str, ...]:
        """Names ``"<node>.<component>"`` of all DoFs, e.g. ``"A1.uy"``."""
        return tuple(f"{n}.{c}" for n in self.node_names for c in DOF_LABELS)

    @property
    def total_mass(self) -> float:
        """Total mass (kg), from the translational rigid-body mode."""
        e = np.zeros(self.n_dof)
        e[0::6] = 1.0
        return float(e @ self.M @ e)

    def node_index(self, name: str) -> int:
        """Index of node ``name`` (raises ``KeyError`` listing the valid names)."""
        try:
            return self.node_names.index(name)
        except ValueError:
            raise KeyError(f"unknown node {name!r}; known: {', '.join(self.node_names)}") from None

    def point_map(self, name: str) -> np.ndarray:
        """Linear map from the physical DoFs to the 6-DoF motion of a named point.

        Parameters
        ----------
        name : str
            Point name (see module docstring), or a node name.

        Returns
        -------
        numpy.ndarray
            Shape (6, n_dof): ``[u; θ]_point = T @ q`` with ``u = u_node + θ × r``.
        """
        if name in self.points:
            node, offset = self.points[name]
        elif name in self.node_names:
            node, offset = self.node_names.index(name), np.zeros(3)
        else:
            raise KeyError(
                f"unknown point {name!r}; known: {', '.join(sorted(self.points))}"
            )
        T = np.zeros((6, self.n_dof))
        sl = slice(6 * node, 6 * node + 6)
        T[:, sl] = np.eye(6)
        T[0:3, 6 * node + 3:6 * node + 6] = -skew(offset)
        return T

    def direction_map(self, name: str, direction: str | np.ndarray) -> np.ndarray:
        """Row map (shape (n_dof,)) of the displacement of a point along a direction.

        Parameters
        ----------
        name : str
            Point name.
        direction : {"x", "y", "z"} or array_like
            Axis name or a 3-vector (normalised internally).
        """
        if isinstance(direction, str):
            axes = {"x": 0, "y": 1, "z": 2}
            if direction not in axes:
                raise ValueError(f"direction = {direction!r} must be 'x', 'y', 'z' or a vector")
            d = np.eye(3)[axes[direction]]
        else:
            d = np.asarray(direction, float)
            d = d / np.linalg.norm(d)
        return d @ self.point_map(name)[0:3]


_End = tuple[int, np.ndarray]


class _Builder:
    def __init__(self) -> None:
        self.names: list[str] = []
        self.xyz: list[np.ndarray] = []
        self.elements: list[tuple[_End, _End, Section, str]] = []

    def node(self, name: str, xyz: tuple[float, float, float] | np.ndarray) -> int:
        p = np.asarray(xyz, float)
        for i, q in enumerate(self.xyz):
            if np.linalg.norm(p - q) < _TOL:
                return i
        self.names.append(name)
        self.xyz.append(p)
        return len(self.names) - 1

    def pos(self, end: _End) -> np.ndarray:
        return self.xyz[end[0]] + end[1]

    def element(self, a: _End, c: _End, sec: Section, group: str) -> None:
        self.elements.append((a, c, sec, group))

    def line(self, a: _End, c: _End, n_el: int, sec: Section, group: str,
             prefix: str) -> list[_End]:
        pi, pj = self.pos(a), self.pos(c)
        ends = [a]
        for k in range(1, n_el):
            ends.append(_at(self.node(f"{prefix}{k}", pi + (pj - pi) * k / n_el)))
        ends.append(c)
        for e0, e1 in itertools.pairwise(ends):
            self.element(e0, e1, sec, group)
        return ends


def _at(node: int) -> _End:
    return (node, np.zeros(3))


def _offset_map(offset: np.ndarray) -> np.ndarray:
    """6×6 map of a rigid offset: ``[u; θ]_point = T @ [u; θ]_node``."""
    T = np.eye(6)
    T[0:3, 3:6] = -skew(offset)
    return T


@lru_cache(maxsize=64)
def assemble_frame(geometry: FrameGeometry, sections: FrameSections) -> FrameModel:
    """Assemble the frame (cached on the frozen inputs).

    Rigid magnets (``sections.magnet is None``, the default) are one node at the
    centroid: the endpieces, the intermediate element and the bracket ends are rigid
    offsets of it, and every element attached there is transformed exactly
    (``Tᵀ K T`` with the rigid offset map ``T``), so no stiff penalty elements enter the
    matrices. Rigid brackets (``sections.bracket is None``) attach the connecting-beam
    and track-rod ends to the magnet body the same way. A :class:`Section` instead of
    ``None`` gives the older flexible chain / bracket elements.

    Parameters
    ----------
    geometry : FrameGeometry
        Frame geometry.
    sections : FrameSections
        Member sections.

    Returns
    -------
    FrameModel
        Assembled model; the same object is returned for equal inputs.
    """
    g, s = geometry, sections
    b = _Builder()
    hm = g.magnet_axis_height
    points: dict[str, tuple[int, np.ndarray]] = {}
    magnet_nodes: dict[str, int] = {}
    end_at: dict[str, _End] = {}
    centre_at: dict[str, _End] = {}
    for j in MAGNETS:
        y, fs = g.side_y(j), g.front_sign(j)
        cx = g.contact_x(j)
        xc = g.magnet_centre_x(j)
        stations = {
            f"{j}_end": fs * g.x_outer,
            f"{j}1": cx["1"],
            f"{j}ZG": cx["ZG"],
            f"{j}_c": xc,
            f"{j}2": cx["2"],
        }
        if s.magnet is None:
            c = b.node(f"{j}_c", (xc, y, hm))
            at = {name: (c, np.array([x - xc, 0.0, 0.0])) for name, x in stations.items()}
        else:
            ids = {name: b.node(name, (x, y, hm)) for name, x in stations.items()}
            chain = sorted(set(ids.values()), key=lambda i: -fs * b.xyz[i][0])
            for a, c2 in itertools.pairwise(chain):
                b.element(_at(a), _at(c2), s.magnet, "magnet")
            at = {name: _at(i) for name, i in ids.items()}
        magnet_nodes[j] = at[f"{j}_c"][0]
        end_at[j] = at[f"{j}_end"]
        centre_at[j] = at[f"{j}_c"]
        for k in ("1", "2", "ZG"):
            n, off = at[f"{j}{k}"]
            points[f"{j}{k}"] = (n, off + np.array([0.0, 0.0, -hm]))
        points[f"{j}_c"] = (magnet_nodes[j], np.zeros(3))
        n, off = at[f"{j}1"]
        points[f"cyl_{j}"] = (n, off + np.array([0.0, 0.0, g.cylinder_height - hm]))

    def bracket(base: _End, name: str, xyz: tuple[float, float, float]) -> _End:
        """End of a bracket from ``base`` to ``xyz``: a rigid offset or a new node."""
        if s.bracket is None:
            return (base[0], base[1] + (np.asarray(xyz, float) - b.pos(base)))
        n = _at(b.node(name, xyz))
        b.element(base, n, s.bracket, "bracket")
        return n

    # connecting beams
    for side, (jf, jr) in (("L", ("A", "B")), ("R", ("C", "D"))):
        y = g.side_y(jf)
        ef = bracket(centre_at[jf], f"beam_{side}_f", (g.magnet_centre_x(jf), y, g.beam_height))
        er = bracket(centre_at[jr], f"beam_{side}_r", (g.magnet_centre_x(jr), y, g.beam_height))
        ends = b.line(ef, er, g.n_beam_elements, s.beam, "beam", f"beam_{side}_")
        mid = min(ends, key=lambda e: float(np.linalg.norm(b.pos(e)
                                                           - np.array([0.0, y, g.beam_height]))))
        points[f"beam_{side}_mid"] = (mid[0], mid[1].copy())
    # track rods
    ry, ys = g.rail_y, g.rail_y - g.stop_lever
    breaks = sorted({ry, ys, 0.0, -ys, -ry}, reverse=True)
    for rod, (jl, jr), fs in (("front", ("A", "C"), 1.0), ("rear", ("B", "D"), -1.0)):
        x = fs * g.x_outer
        key: dict[float, _End] = {}
        key[ry] = bracket(end_at[jl], f"rod_{rod}_y{ry:+.3f}", (x, ry, g.rod_height))
        key[-ry] = bracket(end_at[jr], f"rod_{rod}_y{-ry:+.3f}", (x, -ry, g.rod_height))
        for yb in breaks:
            if yb not in key:
                key[yb] = _at(b.node(f"rod_{rod}_y{yb:+.3f}", (x, yb, g.rod_height)))
        for seg, (y0, y1) in enumerate(itertools.pairwise(breaks)):
            b.line(key[y0], key[y1], g.n_rod_segment_elements, s.rod, "rod", f"rod_{rod}_{seg}_")
        points[f"rod_{rod}_mid"] = (key[0.0][0], key[0.0][1].copy())
        if rod == "front":
            dz = np.array([0.0, 0.0, g.stop_height - g.rod_height])
            points["stop_A"] = (key[ys][0], key[ys][1] + dz)
            points["stop_C"] = (key[-ys][0], key[-ys][1] + dz)
    n = 6 * len(b.names)
    K, M = np.zeros((n, n)), np.zeros((n, n))
    groups = {"beam", "rod", "magnet", "bracket"}
    K_members = {grp: np.zeros((n, n)) for grp in groups}
    for (ni, oi), (nj, oj), sec, grp in b.elements:
        ke, me = element_matrices(b.xyz[ni] + oi, b.xyz[nj] + oj, sec)
        T = np.zeros((12, 12))
        T[0:6, 0:6] = _offset_map(oi)
        T[6:12, 6:12] = _offset_map(oj)
        ke, me = T.T @ ke @ T, T.T @ me @ T
        idx = np.r_[6 * ni:6 * ni + 6, 6 * nj:6 * nj + 6]
        K_members[grp][np.ix_(idx, idx)] += ke
        M[np.ix_(idx, idx)] += me
    for j in MAGNETS:
        i = magnet_nodes[j]
        sl = slice(6 * i, 6 * i + 6)
        M[sl, sl] += np.diag([g.magnet_mass] * 3 + list(g.magnet_inertia))
    for grp in groups:
        K += K_members[grp]
    K, M = 0.5 * (K + K.T), 0.5 * (M + M.T)
    for arr in (K, M, *K_members.values()):
        arr.setflags(write=False)
    xyz = np.array(b.xyz)
    xyz.setflags(write=False)
    return FrameModel(g, s, tuple(b.names), xyz, K, M, K_members, points, magnet_nodes)


def rigid_body_modes(model: FrameModel, about: np.ndarray | None = None) -> np.ndarray:
    """The six rigid-body motions of the frame as columns (n_dof × 6).

    Parameters
    ----------
    model : FrameModel
        Assembled frame.
    about : numpy.ndarray, optional
        Reference point of the rotations (m), default the origin.

    Returns
    -------
    numpy.ndarray
        Columns: unit translations x, y, z and unit rotations about x, y, z.
    """
    c = np.zeros(3) if about is None else np.asarray(about, float)
    R = np.zeros((model.n_dof, 6))
    for i, p in enumerate(model.node_xyz):
        r = p - c
        R[6 * i:6 * i + 3, 0:3] = np.eye(3)
        R[6 * i:6 * i + 3, 3:6] = -skew(r)
        R[6 * i + 3:6 * i + 6, 3:6] = np.eye(3)
    return R


def massless_condensation(K: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Exact static condensation of the DoFs that carry no mass.

    Elastic magnet segments and brackets are massless (the magnet mass is a rigid body
    at its centroid), so ``M`` can be singular; eigen-analysis and reduction therefore
    work on the DoFs with mass, the massless ones following statically.

    Parameters
    ----------
    K, M : numpy.ndarray
        Stiffness (including any supports) and mass matrices, shape (n, n).

    Returns
    -------
    numpy.ndarray
        ``T`` of shape (n, n_m) with ``u = T @ u_m``; columns are unit vectors on the
        DoFs with mass, the massless rows are ``−K_ss⁻¹ K_sm``.
    """
    massless = np.all(M == 0.0, axis=1)
    keep = np.flatnonzero(~massless)
    drop = np.flatnonzero(massless)
    T = np.zeros((K.shape[0], keep.size))
    T[keep, np.arange(keep.size)] = 1.0
    if drop.size:
        Kss = K[np.ix_(drop, drop)]
        Ksm = K[np.ix_(drop, keep)]
        T[drop, :] = -np.linalg.solve(Kss, Ksm)
    return T
