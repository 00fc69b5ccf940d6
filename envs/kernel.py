"""The environment's control period as ONE casadi function: plant step, sensors, reward.

:func:`env_kernel` composes, from the same symbolic model that linearisation and
simulation use, a function

    (x, a, p, z, k, n) -> (x_next, z_next, obs, r, info)

that holds everything a control period computes, so the Python ``step`` of the single
and the batched environments only validates the action, calls it once and reads the
results (the compiled call is the step; Python bookkeeping around it is a few µs):

- ``a`` (n_a): normalised actions, clipped to [-1, 1]; command = nominal + a span per
  channel; the actuator model clips the command to its limits (``applied``);
- ``x_next``: ``n_sub`` fixed RK4 substeps of ``dt / n_sub`` with the inputs and
  parameters held (zero-order hold);
- ``obs`` (n_m): the measured signals at the new state,
  ``(y - offset) * inv_scale + noise_std * n`` clipped to ±``obs_clip``; ``n`` (n_m) is
  the period's standard-normal sensor-noise sample (the env draws them in blocks from
  its seeded generator; zeros when noise-free), so no per-step noise arithmetic is left
  in Python;
- ``z`` (filter and accumulator states, reset per episode): the running means F̄_j of
  the per-magnet brake forces and ā_c of the applied command deviations (first-order
  low-pass, gain ``g``), and the episode integrals ∫F_B v dt, ∫F_dem v dt, ∫v dt,
  ∫(applied_c - nominal_c)/span_c dt and Σ osc² (contract metrics);
- ``r`` = r_vib + r_def + r_cmd + r_u (:mod:`envs.reward` documents the terms);
- ``info`` = [F_B, F̄_B, r_vib, r_def, r_cmd, r_u, intact, a_ok, cmd (n_a),
  applied (n_a)], ``intact`` = 1 if every |alpha_j| <= alpha_max and the state is
  finite, ``a_ok`` = 1 if the actions are finite (comparisons with NaN are false in C,
  so a NaN state or action gives 0; the clips ``fmin``/``fmax`` would hide a NaN).

``k`` holds the per-configuration constants and the per-period demand, so one compiled
function serves every parameter set and scale:
``k = [F_dem, g, w_vib, w_def, w_cmd, w_u, two_sided, alpha_max, obs_clip,
nominal (n_a), span (n_a), offset (n_m), inv_scale (n_m), noise_std (n_m)]``
(``noise_std`` in normalised units).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca

from plant.errors import unknown_choice
from plant.symbolic import PARAM_NAMES, SymbolicModel

__all__ = ["K_HEAD", "KernelLayout", "env_kernel", "obs_function", "rk4_step"]

K_HEAD = ("F_dem", "gain", "w_vib", "w_def", "w_cmd", "w_u", "two_sided", "alpha_max",
          "obs_clip")
"""Scalar entries at the head of the constant vector ``k``."""

INFO_HEAD = ("F_B", "F_B_mean", "r_vib", "r_def", "r_cmd", "r_u", "intact", "a_ok")
"""Scalar entries at the head of the info vector."""

Z_ACC = ("int_Fv", "int_Fdem_v", "int_v", "sum_osc2")
"""Episode accumulators after the filter states in ``z`` (then one ∫ deviation per
command channel)."""


def rk4_step(model: SymbolicModel, dt: float, n_sub: int, x: ca.SX, u: ca.SX,
             p: ca.SX) -> ca.SX:
    """State after ``n_sub`` RK4 substeps of ``dt / n_sub`` (inputs, parameters held)."""
    f = model.f
    h = dt / n_sub
    xk = x
    for _ in range(n_sub):
        k1 = f(xk, u, p)
        k2 = f(xk + 0.5 * h * k1, u, p)
        k3 = f(xk + 0.5 * h * k2, u, p)
        k4 = f(xk + h * k3, u, p)
        xk = xk + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return xk


@dataclass(frozen=True)
class KernelLayout:
    """Sizes and offsets of the kernel's vectors.

    Attributes
    ----------
    n_x, n_a, n_p, n_m, n_v : int
        States, actions (command channels), parameters, measured signals, per-magnet
        brake forces.
    """

    n_x: int
    n_a: int
    n_p: int
    n_m: int
    n_v: int

    @property
    def n_z(self) -> int:
        """Filter states and accumulators."""
        return self.n_v + self.n_a + len(Z_ACC) + self.n_a

    @property
    def n_k(self) -> int:
        """Constants."""
        return len(K_HEAD) + 2 * self.n_a + 3 * self.n_m

    @property
    def n_info(self) -> int:
        """Info entries."""
        return len(INFO_HEAD) + 2 * self.n_a

    @property
    def z_acc(self) -> int:
        """Index of the first accumulator in ``z``."""
        return self.n_v + self.n_a


def env_kernel(model: SymbolicModel, dt: float, n_sub: int, cmd_inputs: Sequence[int],
               u_fixed: Sequence[float], meas: Sequence[str], vib: Sequence[str],
               alphas: Sequence[str], lo: Sequence[float], hi: Sequence[float],
               integrator: str = "rk4") -> tuple[ca.Function, KernelLayout]:
    """Build the control-period function of an environment (see the module docstring).

    Parameters
    ----------
    model : SymbolicModel
        The actuated plant with sensor outputs.
    dt, n_sub : float, int
        Control period (s) and RK4 substeps.
    cmd_inputs : sequence of int
        Model inputs commanded by the actions, in action order.
    u_fixed : sequence of float
        Values of every model input (the commanded ones are overwritten).
    meas : sequence of str
        Observed outputs or states.
    vib : sequence of str
        Per-magnet brake forces whose oscillation is penalised (``F_B`` for one magnet).
    alphas : sequence of str
        Lever/deflection states checked against ``alpha_max``.
    lo, hi : sequence of float
        Limits of the commanded inputs (the actuator model's clips; for ``applied``).
    integrator : {"rk4", "external"}
        ``rk4``: the period is integrated inside the kernel (``x`` is the state at the
        start of the period); ``external``: the caller has already advanced the state
        over the period (the flexible frame's implicit batched step,
        :class:`plant.fixed_step.BatchedStep`), ``x`` is the state at its end and
        ``x_next = x``; sensors, reward and accumulators are the same expressions.
    """
    if integrator not in ("rk4", "external"):
        raise unknown_choice("integrator", integrator, ("rk4", "external"))
    n_x, n_p = model.n_states, int(model.p.numel())
    n_a, n_m, n_v = len(cmd_inputs), len(meas), len(vib)
    lay = KernelLayout(n_x, n_a, n_p, n_m, n_v)
    x = ca.SX.sym("x", n_x)
    a = ca.SX.sym("a", n_a)
    p = ca.SX.sym("p", n_p)
    z = ca.SX.sym("z", lay.n_z)
    k = ca.SX.sym("k", lay.n_k)
    nz = ca.SX.sym("n", n_m)
    F_dem, g, w_vib, w_def, w_cmd, w_u, two_sided, alpha_max, obs_clip = (
        k[i] for i in range(len(K_HEAD)))
    o = len(K_HEAD)
    nom, span = k[o:o + n_a], k[o + n_a:o + 2 * n_a]
    off, inv = k[o + 2 * n_a:o + 2 * n_a + n_m], k[o + 2 * n_a + n_m:o + 2 * n_a + 2 * n_m]
    std = k[o + 2 * n_a + 2 * n_m:o + 2 * n_a + 3 * n_m]

    a_c = ca.fmin(ca.fmax(a, -1.0), 1.0)
    cmd = nom + a_c * span
    u_list = [ca.SX(float(v)) for v in u_fixed]
    for j, i in enumerate(cmd_inputs):
        u_list[i] = cmd[j]
    u = ca.vertcat(*u_list)
    x_next = rk4_step(model, dt, n_sub, x, u, p) if integrator == "rk4" else x

    names = [*meas, "F_B", *vib]
    for name in names:
        if name not in model.outputs and name not in model.state_names:
            raise KeyError(f"{name!r} is neither an output nor a state of model {model.name!r}")
    exprs = ca.vertcat(*[model.outputs[n] if n in model.outputs
                         else model.x[model.state_names.index(n)] for n in names])
    ys = ca.substitute([exprs], [ca.vertcat(model.x, model.u, model.p)],
                       [ca.vertcat(x_next, u, p)])[0]
    y_meas = ys[:n_m]
    F_B = ys[n_m]
    F_c = ys[n_m + 1:]
    obs = ca.fmin(ca.fmax((y_meas - off) * inv + std * nz, -obs_clip), obs_clip)

    lo_v = ca.DM([float(v) for v in lo])
    hi_v = ca.DM([float(v) for v in hi])
    applied = ca.fmin(ca.fmax(cmd, lo_v), hi_v)
    dev = (applied - nom) / span

    mean_c = z[:n_v] + g * (F_c - z[:n_v])
    abar = z[n_v:n_v + n_a] + g * (dev - z[n_v:n_v + n_a])
    osc = (F_c - mean_c) / F_dem
    osc2 = ca.sumsqr(osc)
    mean_tot = ca.sum1(mean_c)
    rel = (F_dem - mean_tot) / F_dem
    r_vib = -w_vib * osc2
    r_def = -w_def * (ca.fmax(rel, 0.0) + two_sided * ca.fmax(-rel, 0.0))
    r_cmd = -w_cmd * ca.sumsqr(abar) / n_a
    r_u = -w_u * ca.sumsqr(a_c) / n_a

    v = p[_v_index(model)]
    acc = z[lay.z_acc:lay.z_acc + len(Z_ACC)]
    acc_next = acc + ca.vertcat(dt * F_B * v, dt * F_dem * v, dt * v, osc2)
    dev_int = z[lay.z_acc + len(Z_ACC):] + dt * dev
    z_next = ca.vertcat(mean_c, abar, acc_next, dev_int)

    al = ca.vertcat(*[x_next[model.state_names.index(n)] for n in alphas])
    ok = ca.SX(1)
    for j in range(al.numel()):
        ok = ok * (ca.fabs(al[j]) <= alpha_max)
    ok = ok * (ca.fabs(ca.sum1(x_next) + F_B) <= 1e300)
    a_ok = ca.fabs(ca.sum1(a)) <= 1e300  # False for NaN or inf actions
    info = ca.vertcat(F_B, mean_tot, r_vib, r_def, r_cmd, r_u, ok, a_ok, cmd, applied)
    r = r_vib + r_def + r_cmd + r_u
    fn = ca.Function("mtb_env", [x, a, p, z, k, nz], [x_next, z_next, obs, r, info],
                     ["x", "a", "p", "z", "k", "n"], ["xn", "zn", "obs", "r", "info"])
    return fn, lay


def obs_function(model: SymbolicModel, lay: KernelLayout, meas: Sequence[str],
                 u_fixed: Sequence[float], name: str = "mtb_env_obs") -> ca.Function:
    """The noise-free normalised observation ``(x, p, k) -> obs`` at the inputs
    ``u_fixed`` (an episode's first observation): ``(y - offset) * inv_scale`` clipped
    to ±``obs_clip``, with ``offset``, ``inv_scale`` and ``obs_clip`` from the kernel's
    constant vector ``k`` (the kernel's observation without its noise term)."""
    n_m = len(meas)
    x = ca.SX.sym("x", lay.n_x)
    p = ca.SX.sym("p", lay.n_p)
    k = ca.SX.sym("k", lay.n_k)
    o = len(K_HEAD)
    na = lay.n_a
    off, inv = k[o + 2 * na:o + 2 * na + n_m], k[o + 2 * na + n_m:o + 2 * na + 2 * n_m]
    clip = k[K_HEAD.index("obs_clip")]
    exprs = ca.vertcat(*[model.outputs[n] if n in model.outputs
                         else model.x[model.state_names.index(n)] for n in meas])
    u = ca.vertcat(*[ca.SX(float(v)) for v in u_fixed])
    y = ca.substitute([exprs], [ca.vertcat(model.x, model.u, model.p)],
                      [ca.vertcat(x, u, p)])[0]
    obs = ca.fmin(ca.fmax((y - off) * inv, -clip), clip)
    return ca.Function(name, [x, p, k], [obs], ["x", "p", "k"], ["obs"])


def _v_index(model: SymbolicModel) -> int:
    names = list(PARAM_NAMES)
    return names.index("v")
