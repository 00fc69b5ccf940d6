"""A frame coupling N lever magnets, built by modal synthesis from shapes and frequencies.

The frame of the four-magnet lever model (docs/model_notes.md) is given
by its frame-only modes: a shape (one entry per magnet, each magnet in its own mirrored
sign convention) and a frequency per mode. With the lever inertia M = I_MG,0 1
(I_MG,0 = m_MG a^2 per magnet, as in the quarter model (3.3)) and mass-normalised shapes
Phi (Phi^T M Phi = 1) the synthesis is

    K   = M Phi diag(omega_k^2) Phi^T M   = sum_k k_k  psi_k psi_k^T,
    D_m = M Phi diag(2 zeta omega_k) Phi^T M = sum_k d_k  psi_k psi_k^T,

with psi_k the unit-norm shapes, k_k = I_ref omega_k^2 the modal stiffness and d_k the
modal damping from the damping ratio D by the same convention as the quarter model
(:func:`plant.derived.rotational_damping` with c = k_k; the printed convention of
(3.2)/(4.19) by default). The shapes must be orthogonal and complete (N modes for N
magnets), so the synthesis reproduces every mode exactly.

The modal stiffness is a property of the frame: ``lever_ref`` is the lateral lever at
which the frame-only frequencies are quoted, k_k = stiffness_factor m_MG lever_ref^2
omega_k^2. A design that moves the stops (smaller ``a``, Design 2) changes the inertia
m_MG a^2 but not the stiffness, as changing ``a`` does in the chapter-4 models
(Fig. 4.4(d)); ``lever_ref=None`` quotes the frequencies at the actual ``a`` instead.
Design 1 (+20 % stiffness at equal mass) is ``stiffness_factor=1.2``.

With two magnets, shapes (+,+), (+,-) and frequencies matching c_rot and 2 b^2 c_x this
is exactly :class:`plant.mechanics.DoubleFrame`; with one magnet it is
:class:`plant.mechanics.SingleFrame`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

from plant import derived
from plant.errors import ModelError
from plant.mechanics import lever_inertia
from plant.symmetry import pattern_matrix

__all__ = ["ModalFrame", "orthonormal_shapes"]


def orthonormal_shapes(shapes: Sequence[Sequence[float]], tol: float = 1e-12) -> np.ndarray:
    """Return the unit-norm shapes as rows; check they are orthogonal and complete.

    Parameters
    ----------
    shapes : sequence of sequence of float
        One shape per mode, one entry per magnet (own sign convention of each magnet).
    tol : float
        Tolerance of the orthogonality check (-).

    Returns
    -------
    numpy.ndarray
        n_modes x n_magnets matrix with orthonormal rows.

    Raises
    ------
    ModelError
        If the shapes are not a square, orthogonal set of non-zero vectors.
    """
    return pattern_matrix({f"mode {k}": v for k, v in enumerate(shapes)}, tol)


class ModalFrame:
    """Frame coupling of N levers by modal synthesis (a :class:`~plant.mechanics.LeverFrame`).

    Parameters
    ----------
    shapes : sequence of sequence of float
        Mode shapes, one per mode (N modes for N magnets), each magnet in its own sign
        convention; orthogonal.
    frequencies_hz : sequence of float
        Frame-only natural frequency of each mode (Hz), > 0.
    lever_ref : float or None
        Lateral lever (m) at which the frequencies hold (modal stiffness
        m_MG lever_ref^2 omega^2); None: at the model's actual ``a``.
    stiffness_factor : float
        Factor on every modal stiffness at equal mass (Design 1: 1.2), > 0.
    """

    def __init__(
        self,
        shapes: Sequence[Sequence[float]],
        frequencies_hz: Sequence[float],
        lever_ref: float | None = None,
        stiffness_factor: float = 1.0,
    ) -> None:
        self.shapes = orthonormal_shapes(shapes)
        f = tuple(float(x) for x in frequencies_hz)
        if len(f) != len(self.shapes):
            raise ModelError(
                f"modal frame: {len(f)} frequencies for {len(self.shapes)} shapes; give one "
                "frequency per mode"
            )
        for k, fk in enumerate(f):
            if not (math.isfinite(fk) and fk > 0.0):
                raise ModelError(f"modal frame: frequency {k} = {fk!r} Hz must be > 0")
        if lever_ref is not None and not (math.isfinite(lever_ref) and lever_ref > 0.0):
            raise ModelError(f"modal frame: lever_ref = {lever_ref!r} m must be > 0 or None")
        if not (math.isfinite(stiffness_factor) and stiffness_factor > 0.0):
            raise ModelError(
                f"modal frame: stiffness_factor = {stiffness_factor!r} must be > 0"
            )
        self.frequencies_hz = f
        self.lever_ref = lever_ref
        self.stiffness_factor = float(stiffness_factor)
        self.n_magnets = len(self.shapes)

    def modal_stiffness(self, p: Mapping[str, ca.SX]) -> list:
        """Modal stiffnesses k_k = factor m_MG lever_ref^2 (2 pi f_k)^2 (N m/rad)."""
        I_ref = (
            lever_inertia(p) if self.lever_ref is None
            else derived.inertia(p["m_MG"], self.lever_ref)
        )
        return [
            self.stiffness_factor * I_ref * (2.0 * math.pi * fk) ** 2
            for fk in self.frequencies_hz
        ]

    def matrices(self, p: Mapping[str, ca.SX], convention: str):
        """Return symbolic (M, K, D_m), n x n, by modal synthesis.

        Parameters
        ----------
        p : mapping of str to casadi.SX
            Symbolic parameters (uses m_MG, a, D).
        convention : {"printed", "textbook"}
            Damping convention of :func:`plant.derived.rotational_damping`.
        """
        n = self.n_magnets
        I = lever_inertia(p)
        k = self.modal_stiffness(p)
        d = [derived.rotational_damping(p["D"], kk, I, convention) for kk in k]
        K = ca.SX.zeros(n, n)
        Dm = ca.SX.zeros(n, n)
        for m in range(n):
            outer = ca.DM(np.outer(self.shapes[m], self.shapes[m]))
            K = K + k[m] * outer
            Dm = Dm + d[m] * outer
        M = ca.diag(ca.vertcat(*([I] * n)))
        return M, K, Dm
