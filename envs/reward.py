"""Reward terms of the track-brake environments, written once for floats and arrays.

Per control period, with the brake force of each magnet F_B,j (N; the total F_B for the
single magnet) at the end of the period, its running mean F̄_B,j (first-order low-pass
with time constant ``tau_mean``), the steady total brake force F_B,ref at the nominal
command (N) and the normalised action a:

- vibration:  r_vib = -w_vib Σ_j ((F_B,j - F̄_B,j) / F_B,ref)²  (oscillating part),
- deficit:    r_def = -w_def max(0, (F_B,ref - Σ_j F̄_B,j) / F_B,ref)  (brake force lost),
- effort:     r_u   = -w_u a².

Per magnet, because in the asymmetric modes of the multi-magnet brakes the magnets'
brake forces oscillate in anti-phase and the total hides the vibration. Over a
stationary stretch the mean of -r_vib / w_vib of the single magnet is the squared RMS
of the oscillating part of F_B relative to F_B,ref (the harness metric
``F_B_vib_rms`` squared and normalised, see tests/test_envs.py).

The functions use only elementwise arithmetic and a sum over the last axis, so that the
single environment and the batched one give bit-identical numbers.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ema_gain", "mean_update", "reward_terms"]


def ema_gain(dt: float, tau: float) -> float:
    """Gain of the discrete first-order low-pass (exact discretisation), (-)."""
    return 1.0 - math.exp(-dt / tau)


def mean_update(mean, F_B, gain):
    """Running mean of F_B after one period (float or array)."""
    return mean + gain * (F_B - mean)


def reward_terms(F_c, mean_c, F_ref, a2, w_vib, w_def, w_u, per_magnet: bool = False):
    """Return ``(r_vib, r_def, r_u)`` (see the module docstring).

    Parameters
    ----------
    F_c, mean_c : float or numpy.ndarray
        Brake force and its running mean (N); with ``per_magnet`` one per magnet on the
        last axis.
    F_ref : float or numpy.ndarray
        Steady total brake force (N), shaped like ``F_c`` without the magnet axis.
    a2 : float or numpy.ndarray
        Sum of the squared normalised actions (-).
    w_vib, w_def, w_u : float
        Weights (-).
    per_magnet : bool
        Whether ``F_c`` and ``mean_c`` carry a last axis over the magnets.
    """
    if per_magnet:
        ref = F_ref[..., None] if isinstance(F_ref, np.ndarray) else F_ref
        osc = (F_c - mean_c) / ref
        osc2 = (osc * osc).sum(axis=-1)
        total = mean_c.sum(axis=-1)
    else:
        osc = (F_c - mean_c) / F_ref
        osc2 = osc * osc
        total = mean_c
    deficit = (F_ref - total) / F_ref
    deficit = deficit * (deficit > 0)
    return -w_vib * osc2, -w_def * deficit, -w_u * a2
