"""The ``four-magnet`` flexible-frame model: one symbolic definition (docs/model_notes.md).

States (casadi SX): the reduced frame coordinates ``q_*`` and their rates ``qd_*``
(Craig–Bampton, mass-normalised, :func:`plant.frame.reduction.reduce_frame`; only the
reduced K, M and point maps of :mod:`plant.frame` enter), two fluxes per magnet
``phi_A1, phi_A2, …`` (one magnetic circuit per endpiece, (3.15)) and optionally the
vehicle speed ``v_veh`` (vehicle-mass DoF). Input ``u_src`` (V) (with
``FrameOptions(loop_sources=True)`` instead one source voltage ``u_src_<loop>`` per
netlist loop, named by the loop's magnets: ``u_src_AD``, ``u_src_BC`` (original),
``u_src_AB``, ``u_src_CD`` (d3)), with ``FrameOptions(cylinder_inputs=True)`` also
``F_cyl_A`` … ``F_cyl_D`` (N, one per corner cylinder, added to the parameter
``F_cyl``). Parameters: the packed :data:`plant.symbolic.PARAM_NAMES` (BrakeParams
fields incl. the frame fields ``e_z``, ``k_contact`` …).

Displacements ``q`` are measured from the undeformed frame resting with every contact
point on the rail top (z = 0), relative to the bogie that moves at the speed v.

Force elements (generalised forces ``Σ_p T_p^T F_p`` with the 3×n_q translation rows
``T_p`` of :meth:`ReducedFrame.point_map`):

- contacts j1, j2, jZG per magnet: unilateral spring-dampers on the penetration
  ``δ = −u_z`` (endpieces) and ``δ = e_z − u_z`` (jZG: the pick-up welding protrudes by
  e_z), smoothed by softplus ``F = k·w·ln(1 + e^{δ/w}) + d·δ̇·σ(δ/w)`` (w =
  ``w_contact``); ``σ(δ/w)`` is the reported contact status (closed if > 0.5);
  the welding contact has its own stiffness ``k_weld``;
- friction (3.6)/(3.7) at j1, j2 from the sliding-velocity vector
  ``(v + u̇_x, u̇_y)`` with μ(|v|) (2.3) or the linear law; the lateral component carries
  the share ``kappa`` of the normal force (documented model uncertainty, docs/model_notes.md);
  at jZG longitudinal only (3.8);
- magnetic circuits at j1, j2: gap (3.11) from the local lateral offset ``u_y`` and the
  vertical gap ``z⁺ = w_g·ln(1 + e^{u_z/w_g})`` (w_g = 1 µm; open part of the endpiece
  position), forces
  (3.16)/(3.17): lateral ``−φ²/(2μ0A)·∂s/∂y`` (restoring) and the attraction
  ``−φ²/(μ0A)`` downward (kept at its full value while the contact is compressed: the
  contact deformation is surface compression, not an air gap);
- actuation cylinders ``−F_cyl`` at ``cyl_j`` (above j1), the frame weight, mechanical
  stops at the front corners A, C: unilateral in x
  (``F_B = k_stop·w·ln(1+e^{−u_x/w})·(1 − c_stop·u̇_x)``, the brake force transmitted to
  the bogie, Hunt–Crossley damping) and laterally a spring beyond the clearance
  ``c_stop_y``.

Coil currents: the netlist's loop currents with the flux rates eliminated exactly
(:meth:`plant.electrical.Netlist.loop_currents`, two circuits per coil).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from plant import magnetic
from plant.designs import Design, design_by_name, netlist_for
from plant.errors import ModelError, unknown_choice
from plant.frame.assembly import assemble_frame
from plant.frame.geometry import CONTACT_POINTS, MAGNETS
from plant.frame.presets import PRESETS as FRAME_PRESETS
from plant.frame.presets import FramePreset
from plant.frame.reduction import ReducedFrame, reduce_frame
from plant.frame.steady import frame_steady_state
from plant.friction import friction_coefficient
from plant.model_info import FrameInfo, LocalForm
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel, param_symbols

__all__ = [
    "CIRCUITS",
    "FrameOptions",
    "build_frame_model",
    "design_preset",
    "frame_model",
    "softplus",
]

#: Magnetic circuits (one per endpiece): A1, A2, B1, ...
CIRCUITS: tuple[str, ...] = tuple(f"{j}{k}" for j in MAGNETS for k in ("1", "2"))
_STOPS = ("A", "C")
#: Smoothing width (m) of the open part of the endpiece gap z+ in the air gap (3.11);
#: fixed and small so a closed contact leaves s(0) = a_hyp + a_0 unchanged whatever the
#: contact-force smoothing ``w_contact`` is.
_W_GAP = 1e-6


@dataclass(frozen=True)
class FrameOptions:
    """Structural options of the frame model (fixed when it is built).

    Attributes
    ----------
    friction_law : {"linear", "fit"}
        Linearised law mu_G + k_mu (|v| - v) or the fit (2.3).
    mu_level : {"high", "mean", "low"}
        Fit level (its factor is the parameter ``mu_k_level``).
    n_modes : int
        Fixed-interface (Craig–Bampton) or free-interface modes of the reduction.
    basis : {"craig-bampton", "free-interface"}
        Reduction basis.
    vehicle_dof : bool
        Add the vehicle speed as a state ``v_veh`` decelerated by the brake force
        (m_veh dv/dt = −F_B); otherwise v is the prescribed parameter ``v``.
    preset : str
        Frame preset of :data:`plant.frame.presets.PRESETS`.
    hf_damping : float
        Extra modal damping ratio of the reduced coordinates far above the modes of
        interest: D_i = D + hf_damping·r⁴/(1 + r⁴), r = f_i / hf_cutoff_hz (numerical
        measure: the stiff boundary coordinates on the closed contacts would otherwise ring
        with D = 0.01 and force tiny integration steps; it changes Re(asym2) by < 1 %).
    hf_cutoff_hz : float
        Corner frequency of that extra damping (Hz).
    cylinder_inputs : bool
        Add one input ``F_cyl_A`` … ``F_cyl_D`` (N) per corner cylinder, added to the
        parameter ``F_cyl`` at ``cyl_j`` (same names as the lever models'
        ``LeverOptions.cylinder_inputs``, so :func:`plant.actuation.actuate` puts one
        valve + cylinder on each corner). Default False (the only input is ``u_src``).
    lateral_relaxation_m : float
        Lateral contact law at the endpieces. 0 (default): Coulomb friction along the
        sliding-velocity vector (3.6)/(3.7). > 0: brush / pre-sliding law with this
        relaxation length σ (m): one state ``xi_<endpiece>`` per endpiece, ξ̇ = v_y −
        |v|·ξ/σ, F_y = −κ·μ·F_N·ξ/σ, i.e. the lateral force follows Coulomb's with a lag
        of σ/|v| (σ ≈ μF_N/k_t, k_t the lateral contact shear stiffness; a physical
        candidate, docs/frame.md). In [0, 1] m.
    loop_sources : bool
        One source voltage per netlist loop (one DC converter per electrical loop):
        inputs ``u_src_<loop>`` (V, loop named by its magnets as the loop currents
        ``i_<loop>``) replace ``u_src``. Each is scaled by the loop's coil count like the
        common source (:class:`plant.electrical.Netlist`), so equal loop voltages equal
        to ``u_src`` give exactly the common-source model. Default False.
    """

    friction_law: str = "fit"
    mu_level: str = "mean"
    n_modes: int = 12
    basis: str = "craig-bampton"
    vehicle_dof: bool = False
    preset: str = "thesis-ch5"
    hf_damping: float = 0.3
    hf_cutoff_hz: float = 1000.0
    cylinder_inputs: bool = False
    loop_sources: bool = False
    mu_table: object = None
    lateral_relaxation_m: float = 0.0

    def __post_init__(self) -> None:
        if self.friction_law not in ("linear", "fit", "table"):
            raise ModelError(f"friction_law {self.friction_law!r}; expected 'linear', 'fit' "
                             "or 'table'")
        if self.mu_level not in ("high", "mean", "low"):
            raise ModelError(f"mu_level {self.mu_level!r}; expected high, mean or low")
        if not (0.0 <= self.lateral_relaxation_m <= 1.0):
            raise ModelError(f"lateral_relaxation_m {self.lateral_relaxation_m!r} m; expected "
                             "a value in [0, 1] (0 = Coulomb along the sliding velocity)")
        if self.preset not in FRAME_PRESETS:
            raise unknown_choice("frame preset", self.preset, FRAME_PRESETS)


def softplus(x, w):
    """Smooth positive part ``w·ln(1 + exp(x/w))`` (overflow-safe), same unit as x."""
    return ca.fmax(x, 0) + w * ca.log1p(ca.exp(-ca.fabs(x) / w))


def _sigmoid(x, w):
    return 0.5 * (1 + ca.tanh(0.5 * x / w))


def design_preset(design: Design, preset: str = "thesis-ch5") -> FramePreset:
    """Frame preset with a design's stiffness factor (equal mass) and stop lever applied."""
    base = FRAME_PRESETS[preset]
    secs = base.sections.scaled(design.stiffness_factor) if design.stiffness_factor != 1.0 \
        else base.sections
    geom = base.geometry
    if design.lever_factor != 1.0:
        geom = replace(geom, stop_lever=geom.stop_lever * design.lever_factor)
    return replace(base, name=f"{base.name}:{design.name}", geometry=geom, sections=secs)


@dataclass(frozen=True, eq=False)
class _Frame:
    reduced: ReducedFrame
    T: dict[str, np.ndarray] = field(default_factory=dict)  # 3 × n_q translation maps
    # generalised weight per g (downward), n_q
    Q_weight: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _frame_data(fp: FramePreset, n_modes: int, basis: str) -> _Frame:
    model = assemble_frame(fp.geometry, fp.sections)
    # the model's modal damping is the parameter D (below), not the reduction's own C
    red = reduce_frame(model, basis, n_modes)
    names = [*CONTACT_POINTS, *(f"cyl_{j}" for j in MAGNETS), *(f"{j}_c" for j in MAGNETS),
             "stop_A", "stop_C", "rod_front_mid", "rod_rear_mid", "beam_L_mid", "beam_R_mid"]
    T = {n: np.asarray(red.point_map(n)[0:3]) for n in names}
    ez = np.zeros(model.n_dof)
    ez[2::6] = 1.0
    Qw = -(red.Phi.T @ (np.asarray(model.M) @ ez))
    return _Frame(red, T, Qw)


def build_frame_model(design: Design, options: FrameOptions = FrameOptions()) -> SymbolicModel:
    """Build the symbolic four-magnet frame model for a design.

    Parameters
    ----------
    design : Design
        Passive design variant (netlist, frame stiffness factor, stop lever factor).
    options : FrameOptions
        Structural options.

    Returns
    -------
    SymbolicModel
        ``info`` holds ``reduced`` (the ReducedFrame), ``n_q``, ``design``, ``netlist``,
        ``maps`` (3 × n_q point maps) and ``frame_preset``.
    """
    fp = design_preset(design, options.preset)
    fr = _frame_data(fp, options.n_modes, options.basis)
    red = fr.reduced
    nq = red.n_q
    netlist = netlist_for(design, default="original")
    netlist.validate(4)
    p, P = param_symbols()
    loop_labels = [netlist.loop_label(k, MAGNETS) for k in range(len(netlist.loops))]
    u: Any  # one symbol per loop (list) or the common source voltage (SX)
    if options.loop_sources:
        u_loops = [ca.SX.sym(f"u_src_{lb}") for lb in loop_labels]
        u = list(u_loops)  # one source per loop (Netlist takes the sequence)
        u_syms, u_names = u_loops, [f"u_src_{lb}" for lb in loop_labels]
    else:
        u = ca.SX.sym("u_src")
        u_syms, u_names = [u], ["u_src"]
    F_cyl_in = {j: ca.SX.sym(f"F_cyl_{j}") for j in MAGNETS} if options.cylinder_inputs \
        else {j: ca.SX(0) for j in MAGNETS}
    qn = red.coordinate_names
    q = ca.vertcat(*[ca.SX.sym(n) for n in qn])
    qd = ca.vertcat(*[ca.SX.sym("qd_" + n[2:]) for n in qn])
    phi = {c: ca.SX.sym(f"phi_{c}") for c in CIRCUITS}
    states = [q, qd, ca.vertcat(*phi.values())]
    state_names = [*qn, *("qd_" + n[2:] for n in qn), *(f"phi_{c}" for c in CIRCUITS)]
    sigma_y = options.lateral_relaxation_m
    xi = {c: ca.SX.sym(f"xi_{c}") for c in CIRCUITS} if sigma_y > 0 else {}
    if xi:
        states.append(ca.vertcat(*xi.values()))
        state_names.extend(f"xi_{c}" for c in CIRCUITS)
    if options.vehicle_dof:
        v_veh = ca.SX.sym("v_veh")
        states.append(v_veh)
        state_names.append("v_veh")
        v = v_veh
    else:
        v = P["v"]
    x = ca.vertcat(*states)

    # the equations are written in local point coordinates (one symbol per point
    # position r and velocity rd) and the point maps r = T q, rd = T qd substituted at the
    # end: the model is unchanged, and its Jacobian factors through the local form
    # (LocalForm, plant/frame/jacobian.py)
    r_loc: dict[str, ca.SX] = {}
    rd_loc: dict[str, ca.SX] = {}

    def pos(name):
        if name not in r_loc:
            r_loc[name] = ca.SX.sym(f"r_{name}", 3)
        return r_loc[name]

    def vel(name):
        if name not in rd_loc:
            rd_loc[name] = ca.SX.sym(f"rd_{name}", 3)
        return rd_loc[name]

    w = P["w_contact"]
    Q = ca.SX.zeros(nq)
    out: dict[str, ca.SX] = {}
    units: dict[str, str] = {}
    applied: list[tuple[str, ca.SX]] = []

    def apply(name, F):
        nonlocal Q
        Q = Q + ca.mtimes(ca.DM(fr.T[name]).T, F)
        applied.append((name, F))

    def put(name, expr, unit):
        out[name] = expr
        units[name] = unit

    # --- magnetic circuits at the endpieces ---------------------------------------
    R_m, F_Ay, F_Az, gap_s, y_off = {}, {}, {}, {}, {}
    for c in CIRCUITS:
        r = pos(c)
        y_off[c] = r[1]
        zg = softplus(r[2], _W_GAP)
        gap_s[c] = magnetic.air_gap(r[1], P["z0"] + zg, P["a_hyp"], P["b_hyp"], P["a_hyp0"])
        R_m[c] = P["R_m0"] + magnetic.reluctance_gap(gap_s[c], P["mu0"], P["A"])
        F_Ay[c] = magnetic.force_y(phi[c], r[1], P["mu0"], P["A"], P["a_hyp"], P["b_hyp"])
        F_Az[c] = magnetic.force_z(phi[c], P["mu0"], P["A"])
        apply(c, ca.vertcat(0, -F_Ay[c], -F_Az[c]))

    # --- electrical netlist (exact elimination, two circuits per coil) -------------
    circuits = [[(phi[f"{j}1"], R_m[f"{j}1"]), (phi[f"{j}2"], R_m[f"{j}2"])] for j in MAGNETS]
    i_loop = netlist.loop_currents(u, P["R_el"], P["N"], P["G"], circuits)
    phidot = {}
    for m, j in enumerate(MAGNETS):
        i_c = i_loop[netlist.loop_of(m)]
        for k in ("1", "2"):
            c = f"{j}{k}"
            phidot[c] = magnetic.flux_rate(phi[c], i_c, P["N"], P["G"], R_m[c])

    # --- contacts and friction -----------------------------------------------------
    F_N, mu_c, F_fx, F_fy, status, pen = {}, {}, {}, {}, {}, {}
    xidot = {}
    for c in CONTACT_POINTS:
        r, rd = pos(c), vel(c)
        weld = c.endswith("ZG")
        delta = (P["e_z"] if weld else 0.0) - r[2]
        k_c = P["k_weld"] if weld else P["k_contact"]
        sig = _sigmoid(delta, w)
        # Hunt-Crossley: damping proportional to the spring force, so the contact never
        # pulls (for separation speeds below 1/c_contact)
        F_N[c] = k_c * softplus(delta, w) * (1 - P["c_contact"] * rd[2])
        status[c], pen[c] = sig, delta
        vx, vy = v + rd[0], rd[1]
        if weld:
            v_abs = (vx**2 + P["v_eps"] ** 2) ** 0.5
        else:
            v_abs = (vx**2 + vy**2 + P["v_eps"] ** 2) ** 0.5
        mu_c[c] = friction_coefficient(
            v_abs, options.friction_law, mu_G=P["mu_G"], k_mu=P["k_mu"], v_ref=P["v"],
            level=options.mu_level, k_level=P["mu_k_level"], table=options.mu_table,
        )
        F_fx[c] = -mu_c[c] * F_N[c] * vx / v_abs
        if weld:
            F_fy[c] = ca.SX(0)
        elif xi:
            # brush / pre-sliding law: the lateral bristle deflection relaxes over the
            # sliding distance sigma_y; steady sliding gives xi = sigma_y vy/|v| (Coulomb)
            xidot[c] = vy - v_abs * xi[c] / sigma_y
            F_fy[c] = -P["kappa"] * mu_c[c] * F_N[c] * xi[c] / sigma_y
        else:
            F_fy[c] = -P["kappa"] * mu_c[c] * F_N[c] * vy / v_abs
        apply(c, ca.vertcat(F_fx[c], F_fy[c], F_N[c]))

    # --- cylinders, weight, stops ----------------------------------------------------
    for j in MAGNETS:
        apply(f"cyl_{j}", ca.vertcat(0, 0, -(P["F_cyl"] + F_cyl_in[j])))
    Q = Q + P["g"] * ca.DM(fr.Q_weight)
    F_stop_x, F_stop_y = {}, {}
    for s in _STOPS:
        r, rd = pos(f"stop_{s}"), vel(f"stop_{s}")
        ds = -r[0]
        F_stop_x[s] = P["k_stop"] * softplus(ds, w) * (1 - P["c_stop"] * rd[0])
        c_y = P["c_stop_y"]
        F_stop_y[s] = -P["k_stop_y"] * (softplus(r[1] - c_y, w) - softplus(-r[1] - c_y, w))
        apply(f"stop_{s}", ca.vertcat(F_stop_x[s], F_stop_y[s], 0))

    # --- equations of motion ---------------------------------------------------------
    omega = np.asarray(red.omega)
    Kd = ca.DM(omega**2)
    r4 = (omega / (2 * np.pi * options.hf_cutoff_hz)) ** 4
    Cd = 2.0 * ca.DM(omega) * P["D"] + ca.DM(2.0 * omega * options.hf_damping * r4 / (1 + r4))
    Q_lin = P["g"] * ca.DM(fr.Q_weight) - Kd * q - Cd * qd
    qdd = Q - Kd * q - Cd * qd
    xdot_parts = [qd, qdd, ca.vertcat(*phidot.values())]
    if xi:
        xdot_parts.append(ca.vertcat(*(xidot[c] for c in CIRCUITS)))
    F_B_total = F_stop_x["A"] + F_stop_x["C"]
    if options.vehicle_dof:
        xdot_parts.append(-F_B_total / P["m_veh"] * _sigmoid(v_veh, 1e-3))
    xdot = ca.vertcat(*xdot_parts)

    # --- outputs -------------------------------------------------------------------------
    for nm in state_names:
        units[nm] = "Wb" if nm.startswith("phi") else ("m/s" if nm == "v_veh" else
                                                       "m" if nm.startswith("xi_") else "-")
    for nm in u_names:
        units[nm] = "V"
    input_syms = list(u_syms)
    input_names = list(u_names)
    if options.cylinder_inputs:
        for j in MAGNETS:
            input_syms.append(F_cyl_in[j])
            input_names.append(f"F_cyl_{j}")
            units[f"F_cyl_{j}"] = "N"
    put("F_B", F_B_total, "N")
    for s in _STOPS:
        put(f"F_B_{s}", F_stop_x[s], "N")
        put(f"F_Bs_y_{s}", F_stop_y[s], "N")
        put(f"u_stop_{s}", pos(f"stop_{s}")[0], "m")
    put("F_R", -sum(F_fx.values()), "N")
    put("F_N_total", sum(F_N.values()), "N")
    for side, mags in (("L", "AB"), ("R", "CD")):
        put(f"F_N_{side}", sum(F_N[c] for c in CONTACT_POINTS if c[0] in mags), "N")
    for c in CONTACT_POINTS:
        put(f"F_N_{c}", F_N[c], "N")
        put(f"closed_{c}", status[c], "-")
        put(f"pen_{c}", pen[c], "m")
        put(f"mu_{c}", mu_c[c], "-")
        put(f"F_Rx_{c}", -F_fx[c], "N")
        put(f"F_Ry_{c}", F_fy[c], "N")
    for c in CIRCUITS:
        put(f"s_{c}", gap_s[c], "m")
        put(f"y_{c}", y_off[c], "m")
        put(f"F_Ay_{c}", F_Ay[c], "N")
        put(f"F_Az_{c}", F_Az[c], "N")
    for j in MAGNETS:
        put(f"y_{j}", pos(f"{j}_c")[1], "m")
    for li, loop in enumerate(netlist.loops):
        nm = "i_" + "".join(MAGNETS[cc] for cc in loop.coils)
        put(nm, i_loop[li], "A")
    # bending proxies: lateral deflection of member midpoints from the chord (m)
    put("bend_rod_front", pos("rod_front_mid")[1] - 0.5 * (pos("A1")[1] + pos("C1")[1]), "m")
    put("bend_rod_rear", pos("rod_rear_mid")[1] - 0.5 * (pos("B1")[1] + pos("D1")[1]), "m")
    put("bend_beam_L", pos("beam_L_mid")[1] - 0.5 * (pos("A_c")[1] + pos("B_c")[1]), "m")
    put("bend_beam_R", pos("beam_R_mid")[1] - 0.5 * (pos("C_c")[1] + pos("D_c")[1]), "m")
    put("E_strain", 0.5 * ca.dot(q, Kd * q), "J")
    # power terms (W): source, resistors, eddy currents, friction, brake-force work
    loop_u = netlist.loop_voltages(u)
    loop_R = netlist.loop_resistances(P["R_el"])
    put("P_el_src", sum(loop_u[k] * i_loop[k] for k in range(len(i_loop))), "W")
    put("P_el_R", -sum(loop_R[k] * i_loop[k] ** 2 for k in range(len(i_loop))), "W")
    put("P_mag_eddy", -sum(P["G"] * phidot[c] ** 2 for c in CIRCUITS), "W")
    put("P_mech_R", sum(F_fx[c] * (v + vel(c)[0]) + F_fy[c] * vel(c)[1]
                        for c in CONTACT_POINTS), "W")
    put("P_mech_B", F_B_total * v, "W")

    # --- steady-state guess: frame at rest, centred flux of a closed contact -----------
    R_c = P["R_m0"] + magnetic.reluctance_gap(
        magnetic.air_gap(0.0, P["z0"], P["a_hyp"], P["b_hyp"], P["a_hyp0"]), P["mu0"], P["A"])
    if options.loop_sources:
        phi0 = ca.vertcat(*[P["N"] * u[netlist.loop_of(m)] / (P["R_el"] * R_c)
                            for m in range(len(MAGNETS)) for _ in ("1", "2")])
    else:
        phi0 = ca.repmat(P["N"] * u / (P["R_el"] * R_c), len(CIRCUITS), 1)
    guess_parts = [ca.SX.zeros(2 * nq), phi0]
    if xi:
        guess_parts.append(ca.SX.zeros(len(xi)))
    if options.vehicle_dof:
        guess_parts.append(P["v"])
    guess = ca.vertcat(*guess_parts)

    # --- point maps substituted: r = T q, rd = T qd ---------------------------------
    names_r, names_rd = list(r_loc), list(rd_loc)
    s_loc = ca.vertcat(*(r_loc[n] for n in names_r), *(rd_loc[n] for n in names_rd))
    s_of_x = ca.vertcat(*(ca.mtimes(ca.DM(fr.T[n]), q) for n in names_r),
                        *(ca.mtimes(ca.DM(fr.T[n]), qd) for n in names_rd))
    # y(x, s): every nonlinear term, so that xdot = B y(x, L x) with constant B and L
    F_loc = ca.vertcat(*(F for _, F in applied))
    rest = xdot[2 * nq:]
    y_loc = ca.vertcat(qd, F_loc, Q_lin, rest)
    n_x = x.numel()
    L = np.zeros((s_loc.numel(), n_x))
    row = 0
    for n in names_r:
        L[row:row + 3, :nq] = fr.T[n]
        row += 3
    for n in names_rd:
        L[row:row + 3, nq:2 * nq] = fr.T[n]
        row += 3
    n_f, n_rest = F_loc.numel(), rest.numel()
    B = np.zeros((n_x, y_loc.numel()))
    B[:nq, :nq] = np.eye(nq)
    B[nq:2 * nq, nq:nq + n_f] = np.vstack([fr.T[nm] for nm, _ in applied]).T
    B[nq:2 * nq, nq + n_f:2 * nq + n_f] = np.eye(nq)
    B[2 * nq:, 2 * nq + n_f:] = np.eye(n_rest)
    keys = list(out)
    subst = ca.substitute([xdot, *(out[k] for k in keys)], [s_loc], [s_of_x])
    xdot = subst[0]
    out = dict(zip(keys, subst[1:], strict=True))
    local = LocalForm(x=x, s=s_loc, y=y_loc, s_of_x=s_of_x, L=L, B=B)

    phi0_idx = 2 * nq
    return SymbolicModel(
        name="four-magnet", x=x, u=ca.vertcat(*input_syms), p=p, xdot=xdot, outputs=out,
        state_names=tuple(state_names), input_names=tuple(input_names), units=units, guess=guess,
        magnet_states=tuple((phi0_idx + 2 * m, phi0_idx + 2 * m + 1) for m in range(4)),
        magnet_names=MAGNETS,
        info=FrameInfo(design=design.name, netlist=netlist.name, options=options, reduced=red,
                       n_q=nq, maps=fr.T, frame_preset=fp, steady_state=_steady_state,
                       local=local),
    )


def _steady_state(model: SymbolicModel, params: BrakeParams, u=None, x0=None):
    """Hook for :func:`plant.operating_point.find_steady_state`."""
    return frame_steady_state(model, params, x0, u=u)


@lru_cache(maxsize=32)
def _cached(design: Design, options: FrameOptions) -> SymbolicModel:
    return build_frame_model(design, options)


def frame_model(
    design: str | Design = "original",
    params: BrakeParams | None = None,
    **options,
) -> SymbolicModel:
    """Cached four-magnet model for a design name (or Design) and parameter structure.

    ``params`` supplies the friction law and level; ``options`` are further
    :class:`FrameOptions` fields (``n_modes``, ``vehicle_dof`` …).
    """
    d = design_by_name(design) if isinstance(design, str) else design
    params = params or BrakeParams()
    opts = FrameOptions(friction_law=params.friction_law, mu_level=params.mu_level,
                        mu_table=params.friction_table(), **options)
    return _cached(d, opts)
