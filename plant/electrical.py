"""Electrical submodel: a netlist of loops of series coils, in parallel on one source.

Each :class:`Loop` holds the coils (magnets) it connects in series. Every coil drives
one or more magnetic circuits (one per magnet in the lever models, two per magnet in
the frame model, (3.15)). With the loop current i_k, Kirchhoff and Faraday give

    u_k = R_k i_k + N sum_{c in k} dphi_c/dt                      (3.18)-(3.23)
    N i_k = R_m,c phi_c + G dphi_c/dt        for each circuit c    (3.9)/(3.15)

The current is algebraic: eliminating dphi_c/dt exactly gives

    i_k = (G u_k + N sum_c R_m,c phi_c) / (G R_k + m_k N^2),

with m_k the number of magnetic circuits in loop k, and then the flux ODE
dphi_c/dt = (N i_k - R_m,c phi_c) / G. No circuit equation is differentiated or solved
numerically.

Scaling convention (thesis 3.3.1): a loop of n coils in series has the resistance
n R_el and the source voltage n u_src ("to generate the same electric current as in the
single magnet model the source voltage is doubled"), so the series double model has
2 R_el and 2 u_src, and its linearisation equals (4.35) with e = N^2 / (2 G R_el).
Set ``scale_with_coils=False`` for a loop fed by u_src with resistance R_el as printed
in (3.22)/(3.23).

Per-loop sources: :meth:`Netlist.loop_currents` and :meth:`Netlist.loop_voltages` also
take one source voltage per loop (one DC converter per loop, e.g. the frame model's
``FrameOptions(loop_sources=True)``); the same coil-count scaling applies to each.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from plant.errors import ModelError, unknown_choice

__all__ = [
    "NETLISTS",
    "Loop",
    "Netlist",
    "netlist_by_name",
]


@dataclass(frozen=True)
class Loop:
    """One loop: coils (magnet indices) in series on the common source.

    Attributes
    ----------
    coils : tuple of int
        Indices of the magnets whose coils are in this loop.
    """

    coils: tuple[int, ...]


@dataclass(frozen=True)
class Netlist:
    """Loops of series coils connected in parallel to one voltage source.

    Attributes
    ----------
    name : str
        Name of the topology (``single``, ``series``, ``parallel``, ``original`` ...).
    loops : tuple of Loop
        The loops; every magnet appears in exactly one loop.
    scale_with_coils : bool
        If True a loop of n coils has n R_el and n u_src (thesis 3.3.1).
    """

    name: str
    loops: tuple[Loop, ...]
    scale_with_coils: bool = True

    @property
    def n_magnets(self) -> int:
        """Number of magnets (coils) in the netlist."""
        return sum(len(loop.coils) for loop in self.loops)

    def validate(self, n_magnets: int) -> None:
        """Check that each of ``n_magnets`` magnets is in exactly one loop."""
        seen = [c for loop in self.loops for c in loop.coils]
        if sorted(seen) != list(range(n_magnets)):
            raise ModelError(
                f"netlist {self.name!r} connects coils {sorted(seen)}; expected each of "
                f"0..{n_magnets - 1} exactly once"
            )

    def loop_of(self, magnet: int) -> int:
        """Index of the loop that holds ``magnet``."""
        for k, loop in enumerate(self.loops):
            if magnet in loop.coils:
                return k
        raise ModelError(f"magnet {magnet} is in no loop of netlist {self.name!r}")

    def loop_currents(self, u_src, R_el, N, G, circuits):
        """Loop currents (A) with the flux derivatives eliminated exactly.

        Parameters
        ----------
        u_src : scalar, casadi expression, or sequence of them
            Source voltage (V); or one voltage per loop (in loop order) when each loop
            has its own source (a loop of n coils then gets n u_src[k] with
            ``scale_with_coils``).
        R_el : scalar or casadi expression
            Resistance of one coil's share (Ohm).
        N, G : scalar or casadi expression
            Windings (-) and eddy-current factor (1/Ohm).
        circuits : sequence of sequence of (phi, R_m)
            For each magnet, its magnetic circuits as pairs of flux (Wb) and total
            reluctance R_m,fe + R_m,ls (A/(V s)).

        Returns
        -------
        list
            One current per loop, in loop order.
        """
        currents = []
        u_loops = self.loop_voltages(u_src)
        for k, loop in enumerate(self.loops):
            n = len(loop.coils) if self.scale_with_coils else 1
            u_k = u_loops[k]
            R_k = n * R_el
            m_k = sum(len(circuits[c]) for c in loop.coils)
            drive = sum(R_m * phi for c in loop.coils for phi, R_m in circuits[c])
            currents.append((G * u_k + N * drive) / (G * R_k + m_k * N**2))
        return currents

    def loop_voltages(self, u_src) -> list:
        """Source voltage (V) applied to each loop.

        ``u_src`` is the common source voltage, or a sequence with one source voltage per
        loop (loop order; each scaled by the loop's coil count like the common one).
        """
        if isinstance(u_src, list | tuple):
            if len(u_src) != len(self.loops):
                raise ModelError(
                    f"netlist {self.name!r} has {len(self.loops)} loops; got "
                    f"{len(u_src)} loop source voltages"
                )
            sources = list(u_src)
        else:
            sources = [u_src] * len(self.loops)
        return [
            (len(loop.coils) if self.scale_with_coils else 1) * u_k
            for loop, u_k in zip(self.loops, sources, strict=True)
        ]

    def loop_label(self, k: int, magnet_names: Sequence[str]) -> str:
        """Label of loop ``k`` from its magnets' names (e.g. ``AD`` for coils 0, 3)."""
        return "".join(magnet_names[c] for c in self.loops[k].coils)

    def loop_resistances(self, R_el) -> list:
        """Resistance (Ohm) of each loop."""
        return [
            (len(loop.coils) if self.scale_with_coils else 1) * R_el for loop in self.loops
        ]


def _loops(groups: Sequence[Sequence[int]]) -> tuple[Loop, ...]:
    return tuple(Loop(tuple(g)) for g in groups)


# Magnet order of the four-magnet models: A (left front), B (left rear), C (right front),
# D (right rear) = 0, 1, 2, 3.
NETLISTS: dict[str, Netlist] = {
    "single": Netlist("single", _loops([[0]])),
    "series": Netlist("series", _loops([[0, 1]])),
    "parallel": Netlist("parallel", _loops([[0], [1]])),
    "original": Netlist("original", _loops([[0, 3], [1, 2]])),
    "d3": Netlist("d3", _loops([[0, 1], [2, 3]])),
    "parallel4": Netlist("parallel4", _loops([[0], [1], [2], [3]])),
}
"""Named topologies: single (3.18), double series (3.19), double parallel (3.20)/(3.21),
four-magnet original diagonal pairs A+D, B+C (3.22)/(3.23), Design 3 lengthwise pairs
A+B, C+D, and four separate loops."""


def netlist_by_name(name: str) -> Netlist:
    """Return a named netlist (see :data:`NETLISTS`)."""
    try:
        return NETLISTS[name]
    except KeyError:
        raise unknown_choice("netlist", name, NETLISTS) from None
