"""Reward of the track-brake environments and the braking-force contract.

The brake control unit demands a mean brake force F_dem (the steady brake force of the
episode's plant at the nominal commands: nominal source voltage, nominal cylinder
force; along the speed in a braking episode) and holds the nominal commands; a damping
controller acts around them. Per control period, with the brake force of each magnet
F_B,j (N; the total F_B for one magnet) at the end of the period, its running mean F̄_B,j
(first-order low-pass, time constant ``tau_mean``), the applied command deviation
d_c = (applied_c - nominal_c) / span_c of each of the n_a channels, its running mean d̄_c
(same low-pass) and the normalised actions a_c:

- vibration:  r_vib = -w_vib Σ_j ((F_B,j - F̄_B,j) / F_dem)²  (oscillating part),
- force:      r_def = -w_def |F_dem - Σ_j F̄_B,j| / F_dem  (``reward="contract"``:
  a mean force above the demand costs as much as one below it), or
  -w_def max(0, (F_dem - Σ_j F̄_B,j) / F_dem) (``reward="deficit"``, the v0 reward),
- mean command: r_cmd = -w_cmd Σ_c d̄_c² / n_a  (contract only: winning by raising the
  mean voltage or pressure is penalised even where it would not raise the force),
- effort:     r_u = -w_u Σ_c a_c² / n_a.

Per magnet, because in the asymmetric modes of the multi-magnet brakes the magnets'
brake forces oscillate in anti-phase and the total hides the vibration. Over a
stationary stretch the mean of -r_vib / w_vib of the single magnet is the squared RMS
of the oscillating part of F_B relative to F_dem (the harness metric ``F_B_vib_rms``
squared and normalised, see tests/test_envs.py).

The terms are evaluated inside the compiled kernel (:mod:`envs.kernel`), once for the
single and the batched environments. At the end of an episode ``info["contract"]``
(:func:`contract_summary`) reports the equivalent brake force (1.19) against the
demanded one and the mean command deviations, so a policy that damps by raising the
mean force or command is visible as such.
"""

from __future__ import annotations

import math

import numpy as np

from envs.kernel import Z_ACC, KernelLayout

__all__ = ["contract_summary", "ema_gain"]


def ema_gain(dt: float, tau: float) -> float:
    """Gain of the discrete first-order low-pass (exact discretisation), (-)."""
    return 1.0 - math.exp(-dt / tau)


def contract_summary(z: np.ndarray, lay: KernelLayout, n_steps: int, dt: float,
                     cmd_names: tuple[str, ...]) -> dict:
    """Braking-force contract metrics of an episode from the kernel's accumulators.

    Returns
    -------
    dict
        ``F_B_eq`` (N): equivalent brake force (1.19) ∫F_B v dt / ∫v dt over the
        episode; ``F_B_demand`` (N): the same of the demanded force; ``F_B_eq_ratio``
        (-): their ratio; ``cmd_mean_dev`` (-): per channel, the mean applied command
        deviation from nominal in units of its span (name -> value);
        ``F_B_vib_rms_rel`` (-): RMS of the per-magnet oscillating parts relative to
        the demanded force (root of the mean of Σ_j osc_j²).
    """
    acc = z[lay.z_acc:lay.z_acc + len(Z_ACC)]
    dev = z[lay.z_acc + len(Z_ACC):]
    T = max(n_steps, 1) * dt
    int_Fv, int_Fdv, int_v, s_osc = (float(v) for v in acc)
    eq = int_Fv / int_v if int_v > 0 else float("nan")
    dem = int_Fdv / int_v if int_v > 0 else float("nan")
    return {
        "F_B_eq": eq, "F_B_demand": dem,
        "F_B_eq_ratio": eq / dem if dem else float("nan"),
        "cmd_mean_dev": {n: float(d) / T for n, d in zip(cmd_names, dev, strict=True)},
        "F_B_vib_rms_rel": math.sqrt(s_osc / max(n_steps, 1)),
        "steps": int(n_steps),
    }
