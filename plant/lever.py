"""Assembly of the lever models: n quarter models on a frame, with a netlist.

This is the one symbolic definition of the single (n = 1), double (n = 2, series or
parallel) and four-magnet lever models. Per magnet j (states alpha_j, omega_j, phi_j):

- contact point kinematics (Fig. 3.4, (4.23)): sliding velocity
  v_x = v - a omega_j, v_y = -l omega_j, lateral air-gap offset y_j = l alpha_j;
- friction (3.6)/(3.7): F_x = mu(|v|) F_N v_x/|v| against the sliding direction, and a
  lateral part kappa mu(|v|) F_N v_y/|v| (kappa = 0 in chapter 4, where v >> l omega and
  the lateral component is neglected); normal force F_N = F_A,z + F_cyl;
- magnetic forces (3.13)/(3.14) with the air gap (3.11) at (y_j, z_0);
- moments a F_x - l F_A,y - l F_y (the last with the lateral friction force);
- flux ODE (3.9) with the loop current eliminated exactly (:mod:`plant.electrical`).

Outputs: per magnet F_R (longitudinal friction force), F_Ry, F_Ay, F_Az, F_N, mu, s, F_B
(brake force at the joint), the total F_B, loop currents, and the power terms of the
energy balance (4.21)-(4.34) (see :func:`_power_outputs`).

Brake force sign (docs/model_notes.md on (4.22)): longitudinal momentum of the point mass
m_MG, which sits at the lateral arm a and moves with x-velocity v - a omega, gives
F_B = F_R - m_MG a alpha''. (4.22) prints + a m_MG alpha''; with that sign F_B would be
in anti-phase with alpha, while the thesis says (and Fig. 2.6 measures) in phase. We
follow the momentum balance.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca

from plant import magnetic
from plant.electrical import Netlist, netlist_by_name
from plant.errors import ModelError, unknown_choice
from plant.friction import friction_coefficient, speed_magnitude
from plant.mechanics import DoubleFrame, LeverFrame, SingleFrame
from plant.model_info import LeverInfo
from plant.symbolic import SymbolicModel, param_symbols

__all__ = ["LeverOptions", "build_lever_model"]


@dataclass(frozen=True)
class LeverOptions:
    """Structural options of a lever model (fixed when the model is built).

    Attributes
    ----------
    damping_convention : {"printed", "textbook"}
        How d_rot follows from D (see :func:`plant.derived.rotational_damping`).
    friction_law : {"linear", "fit"}
        Linearised law of Section 3.1.1 or the fit (2.3).
    mu_level : {"high", "mean", "low"}
        Fit level (its factor is a parameter, ``mu_k_level``).
    lateral_friction : bool
        Include the lateral friction component (share ``kappa``) and the lateral sliding
        speed in |v|. False reproduces chapter 4 exactly.
    cylinder_inputs : bool
        Add one input ``F_cyl_<m>`` (N) per magnet that adds to that magnet's normal
        force on top of the parameter F_cyl (individually controlled cylinders, used by
        plant/actuators.py). False (default): the model has the single input u_src.
    lateral_law : {"vector", "split"}
        How ``kappa`` enters when ``lateral_friction`` is on. ``vector``: the friction
        force lies along the sliding velocity, F_x = mu F_N v_x/|v|, with its lateral
        component scaled, F_y = kappa mu F_N v_y/|v|. ``split``: a share kappa of F_N sits
        on contacts with Coulomb friction along the sliding velocity ((3.6)/(3.7)), and
        the rest on contacts with longitudinal friction only, like the intermediate
        elements (3.8): F_x = (1 - kappa) mu(|v_x|) F_N v_x/|v_x| + kappa mu(|v|) F_N
        v_x/|v|, F_y = kappa mu(|v|) F_N v_y/|v|. Both linearise to the same matrices,
        including the lateral damping l^2 kappa mu F_N / v. They differ only at second
        order in l omega / v, and ``split`` with kappa = 0 is chapter 4 exactly.
    """

    damping_convention: str = "printed"
    friction_law: str = "linear"
    mu_level: str = "mean"
    lateral_friction: bool = False
    cylinder_inputs: bool = False
    lateral_law: str = "vector"
    mu_table: object = None
    """Tabulated μ(v) (:class:`plant.friction_table.MuTable`) of ``friction_law="table"``."""
    loop_sources: bool = False


def _suffixes(n: int) -> tuple[str, ...]:
    if n == 1:
        return ("",)
    return tuple("ABCDEFGH"[:n])


def _name(base: str, suffix: str) -> str:
    return f"{base}_{suffix}" if suffix else base


def _loop_name(netlist: Netlist, suffixes: tuple[str, ...], k: int) -> str:
    coils = netlist.loops[k].coils
    if len(suffixes) == 1:
        return "i"
    return "i_" + "".join(suffixes[c] for c in coils)


def build_lever_model(
    name: str,
    frame: LeverFrame,
    netlist: Netlist,
    options: LeverOptions = LeverOptions(),
    magnet_names: tuple[str, ...] | None = None,
    param_map: Callable[[dict[str, ca.SX]], dict[str, ca.SX]] | None = None,
    info: LeverInfo | None = None,
) -> SymbolicModel:
    """Build the symbolic lever model of ``frame`` wired by ``netlist``.

    Parameters
    ----------
    name : str
        Model name.
    frame : LeverFrame
        Frame coupling (mass, stiffness, damping in the alpha coordinates).
    netlist : Netlist
        Electrical topology over the frame's magnets.
    options : LeverOptions
        Structural options.
    magnet_names : tuple of str, optional
        Suffixes of the magnets' names; default ``""`` for one magnet, A, B, ... else.
    param_map : callable, optional
        Maps the name -> symbol dict of the parameter vector to the expressions the
        model uses (e.g. a design's factor on ``a``); the parameter vector itself is
        unchanged, so ``pack_params`` still applies.
    info : LeverInfo, optional
        Family metadata (e.g. the four-magnet lever's sign patterns); ``netlist`` and
        ``options`` are filled in here.

    Returns
    -------
    SymbolicModel
    """
    n = frame.n_magnets
    netlist.validate(n)
    sfx = magnet_names or _suffixes(n)
    p, P = param_symbols()
    if param_map is not None:
        P = param_map(dict(P))
    u: Any  # one symbol per loop (list) or the common source voltage (SX)
    if options.loop_sources:
        if len(netlist.loops) < 2:
            raise ModelError(
                f"loop_sources: netlist {netlist.name!r} of model {name!r} has one loop; "
                "one source per loop needs at least two loops (e.g. double-parallel, "
                "four-magnet-lever)"
            )
        u_names = tuple("u_src_" + netlist.loop_label(k, sfx) for k in range(len(netlist.loops)))
        u_in = [ca.SX.sym(nm) for nm in u_names]
        u = list(u_in)
    else:
        u_names = ("u_src",)
        u_in = [ca.SX.sym("u_src")]
        u = u_in[0]

    alpha = [ca.SX.sym(_name("alpha", s)) for s in sfx]
    omega = [ca.SX.sym(_name("omega", s)) for s in sfx]
    phi = [ca.SX.sym(_name("phi", s)) for s in sfx]
    x = ca.vertcat(*[v for j in range(n) for v in (alpha[j], omega[j], phi[j])])
    state_names = tuple(_name(b, s) for s in sfx for b in ("alpha", "omega", "phi"))

    M, K, Dm = frame.matrices(P, options.damping_convention)
    a, l = P["a"], P["l"]

    # Magnetic circuits: gap, reluctance, forces.
    y_gap = [l * alpha[j] for j in range(n)]
    s = [magnetic.air_gap(y_gap[j], P["z0"], P["a_hyp"], P["b_hyp"], P["a_hyp0"])
         for j in range(n)]
    R_ls = [magnetic.reluctance_gap(s[j], P["mu0"], P["A"]) for j in range(n)]
    R_m = [P["R_m0"] + R_ls[j] for j in range(n)]
    F_Ay = [magnetic.force_y(phi[j], y_gap[j], P["mu0"], P["A"], P["a_hyp"], P["b_hyp"])
            for j in range(n)]
    F_Az = [magnetic.force_z(phi[j], P["mu0"], P["A"]) for j in range(n)]

    # Electrical netlist: loop currents eliminated exactly, flux ODEs.
    circuits = [[(phi[j], R_m[j])] for j in range(n)]
    i_loop = netlist.loop_currents(u, P["R_el"], P["N"], P["G"], circuits)
    i_coil = [i_loop[netlist.loop_of(j)] for j in range(n)]
    phidot = [magnetic.flux_rate(phi[j], i_coil[j], P["N"], P["G"], R_m[j]) for j in range(n)]

    # Friction at the contact point of each lever.
    F_N = [F_Az[j] + P["F_cyl"] for j in range(n)]
    f_in = [ca.SX.sym(_name("F_cyl", s) if n > 1 else "F_cyl_in") for s in sfx] \
        if options.cylinder_inputs else []
    F_N = [F_N[j] + f_in[j] for j in range(n)] if f_in else F_N
    v_x = [P["v"] - a * omega[j] for j in range(n)]
    v_y = [-l * omega[j] for j in range(n)]
    if options.lateral_friction:
        v_abs = [speed_magnitude(v_x[j], v_y[j], P["v_eps"]) for j in range(n)]
    else:
        v_abs = [speed_magnitude(v_x[j], 0.0, P["v_eps"]) for j in range(n)]
    mu = [
        friction_coefficient(
            v_abs[j], options.friction_law, mu_G=P["mu_G"], k_mu=P["k_mu"], v_ref=P["v"],
            level=options.mu_level, k_level=P["mu_k_level"], table=options.mu_table,
        )
        for j in range(n)
    ]
    F_R = [mu[j] * F_N[j] * v_x[j] / v_abs[j] for j in range(n)]  # against +x sliding
    if options.lateral_friction and options.lateral_law == "split":
        v_long = [speed_magnitude(v_x[j], 0.0, P["v_eps"]) for j in range(n)]
        mu_long = [
            friction_coefficient(
                v_long[j], options.friction_law, mu_G=P["mu_G"], k_mu=P["k_mu"],
                v_ref=P["v"], level=options.mu_level, k_level=P["mu_k_level"],
                table=options.mu_table,
            )
            for j in range(n)
        ]
        F_R = [
            (1 - P["kappa"]) * mu_long[j] * F_N[j] * v_x[j] / v_long[j]
            + P["kappa"] * F_R[j]
            for j in range(n)
        ]
    elif options.lateral_law not in ("vector", "split"):
        raise unknown_choice("lateral_law", options.lateral_law, ("vector", "split"))
    if options.lateral_friction:
        F_Ry = [P["kappa"] * mu[j] * F_N[j] * v_y[j] / v_abs[j] for j in range(n)]
    else:
        F_Ry = [ca.SX(0) for _ in range(n)]

    # Moments about each joint (3.3): friction lever a, magnetic and lateral friction l.
    tau = ca.vertcat(*[a * F_R[j] - l * F_Ay[j] + l * F_Ry[j] for j in range(n)])
    alpha_v = ca.vertcat(*alpha)
    omega_v = ca.vertcat(*omega)
    alphadd = ca.solve(M, tau - Dm @ omega_v - K @ alpha_v)

    xdot = ca.vertcat(*[v for j in range(n) for v in (omega[j], alphadd[j], phidot[j])])

    # Outputs.
    outputs: dict[str, ca.SX] = {}
    units: dict[str, str] = {}
    for nm, unit in zip(state_names, ("rad", "rad/s", "Wb") * n, strict=True):
        units[nm] = unit
    for nm in u_names:
        units[nm] = "V"
    for f in f_in:
        units[f.name()] = "N"
    m_a = P["m_MG"] * a
    F_B = [F_R[j] - m_a * alphadd[j] for j in range(n)]
    outputs["F_B"] = sum(F_B)
    units["F_B"] = "N"
    for j, sj in enumerate(sfx):
        per = {
            "F_B": (F_B[j], "N"), "F_R": (F_R[j], "N"), "F_Ry": (F_Ry[j], "N"),
            "F_Ay": (F_Ay[j], "N"), "F_Az": (F_Az[j], "N"), "F_N": (F_N[j], "N"),
            "mu": (mu[j], "-"), "s": (s[j], "m"),
        }
        for base, (expr, unit) in per.items():
            nm = _name(base, sj)
            if nm in outputs:  # single model: F_B already set
                continue
            outputs[nm] = expr
            units[nm] = unit
    for k in range(len(netlist.loops)):
        nm = _loop_name(netlist, sfx, k)
        outputs[nm] = i_loop[k]
        units[nm] = "A"

    powers = _power_outputs(
        P, u, netlist, i_loop, phi, phidot, R_ls, F_Ay, F_R, F_Ry, F_N, mu, v_x, v_y, v_abs,
        alpha_v, omega_v, alphadd, M, K, Dm, F_B, sfx,
    )
    for nm, expr in powers.items():
        outputs[nm] = expr
        units[nm] = "W"

    # Steady-state guess: alpha = 0, flux of the centred magnet with its loop current.
    R_m_centre = P["R_m0"] + magnetic.reluctance_gap(
        magnetic.air_gap(0.0, P["z0"], P["a_hyp"], P["b_hyp"], P["a_hyp0"]), P["mu0"], P["A"]
    )
    u_mag = [u[netlist.loop_of(j)] for j in range(n)] if options.loop_sources else [u] * n
    phi0 = [P["N"] * u_mag[j] / (P["R_el"] * R_m_centre) for j in range(n)]
    guess = ca.vertcat(*[v for j in range(n) for v in (ca.SX(0), ca.SX(0), phi0[j])])

    return SymbolicModel(
        name=name, x=x, u=ca.vertcat(*u_in, *f_in), p=p, xdot=xdot, outputs=outputs,
        state_names=state_names, input_names=(*u_names, *(f.name() for f in f_in)),
        units=units, guess=guess,
        magnet_states=tuple(tuple(3 * j + k for k in range(3)) for j in range(n)),
        magnet_names=sfx,
        info=(info or LeverInfo()).with_(netlist=netlist.name, options=options),
    )


def _power_outputs(P, u, netlist, i_loop, phi, phidot, R_ls, F_Ay, F_R, F_Ry, F_N, mu,
                   v_x, v_y, v_abs, alpha, omega, alphadd, M, K, Dm, F_B, sfx):
    """Power terms of the energy balance (4.21)-(4.34), each in W.

    Sign convention: every term is the power *into* the subsystem its prefix names
    (mech, mag, el), so each subsystem's terms add up to zero at every instant:

    - mechanical: P_mech_B + P_mech_R + P_mech_diss + P_mech_ls + P_mech_kin
      + P_mech_pot = 0,
    - magnetic: -P_el_coil - P_mech_ls + P_mag_fe + P_mag_ls + P_mag_eddy = 0,
    - electrical: P_el_src + P_el_R + P_el_coil = 0,

    and the total is P_mech_B + P_mech_R + P_mech_diss + P_mag_eddy + P_el_src + P_el_R
    plus the storage terms (4.34). Corrections to the printed equations (docs/model_notes.md):
    (4.23) has no alpha'' and carries the minus sign of dissipation; P_mech_ls follows the
    -l F_A,y moment of (3.3), not (4.24)'s sign; (4.29) includes 1/2 phi^2 dR_ls/dt, which
    is exactly the air-gap mechanical power. The kinetic energy is the inertial-frame
    energy of the point masses at constant v: E_kin = 1/2 alpha'^T M alpha' - m a v sum
    alpha'; its v-dependent part integrates to zero over a period, as (4.21) assumes.
    """
    n = len(phi)
    a, l, v = P["a"], P["l"], P["v"]
    mu0A = P["mu0"] * P["A"]
    m_a = P["m_MG"] * a
    out = {}
    out["P_mech_B"] = sum(F_B) * v
    out["P_mech_R"] = -sum(F_R[j] * v_x[j] + F_Ry[j] * v_y[j] for j in range(n))
    out["P_mech_diss"] = -ca.dot(omega, Dm @ omega)
    out["P_mech_ls"] = -sum(l * F_Ay[j] * omega[j] for j in range(n))
    out["P_mech_kin"] = -(ca.dot(omega, M @ alphadd) - m_a * v * ca.sum1(alphadd))
    out["P_mech_pot"] = -ca.dot(omega, K @ alpha)
    loop_u = netlist.loop_voltages(u)
    loop_R = netlist.loop_resistances(P["R_el"])
    out["P_el_src"] = sum(loop_u[k] * i_loop[k] for k in range(len(i_loop)))
    out["P_el_R"] = -sum(loop_R[k] * i_loop[k] ** 2 for k in range(len(i_loop)))
    out["P_el_coil"] = -sum(
        i_loop[netlist.loop_of(j)] * P["N"] * phidot[j] for j in range(n)
    )
    out["P_mag_fe"] = -sum(P["R_m0"] * phi[j] * phidot[j] for j in range(n))
    dRls = [
        magnetic.air_gap_dy(l * alpha[j], P["a_hyp"], P["b_hyp"]) * l * omega[j] / mu0A
        for j in range(n)
    ]
    out["P_mag_ls"] = -sum(
        R_ls[j] * phi[j] * phidot[j] + 0.5 * phi[j] ** 2 * dRls[j] for j in range(n)
    )
    out["P_mag_eddy"] = -sum(P["G"] * phidot[j] ** 2 for j in range(n))
    return out


_FRAMES: dict[str, tuple[type[LeverFrame], str]] = {
    "single": (SingleFrame, "single"),
    "double-series": (DoubleFrame, "series"),
    "double-parallel": (DoubleFrame, "parallel"),
}


@lru_cache(maxsize=64)
def cached_lever_model(name: str, options: LeverOptions) -> SymbolicModel:
    """Build (once per name and options) one of the chapter-3 lever models."""
    try:
        frame_cls, net = _FRAMES[name]
    except KeyError:
        raise unknown_choice("lever model", name, _FRAMES) from None
    return build_lever_model(name, frame_cls(), netlist_by_name(net), options)
