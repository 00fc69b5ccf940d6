"""Constrained linear MPC for the pressure actuator (valve rate limit and pressure range).

Why: the pneumatic valve (plant/actuators.py, :class:`PneumaticCylinder`) follows
p_cyl' = clip((p_cmd - p_cyl)/T_p, +-dp_max) with 0 <= p_cmd <= p_max. An LQR knows
neither limit; from a developed 1 mm asym2 vibration on the flexible frame it asks for
more than the valve can give and the loop saturates (docs/control.md, "What the valve
needs"). The MPC keeps the commands inside what the valve can follow:

- range:      0 <= p_cmd <= p_max                      (per corner),
- rate:       |p_cmd - p_cyl| <= T_p dp_max            (the valve stays out of its rate
  clip, so the linear prediction is exact there),

over a horizon of N samples at the controller's sample period T, with the inputs held
over blocks of ``block`` samples (move blocking: N / block free moves per input). The
cost is the discrete LQR's (Bryson weights, ``design_lqr``) with the Riccati solution as
terminal weight, so without active constraints the MPC equals the LQR (tested).

The QP is condensed offline (constant Hessian and constraint matrix; only the linear
term and the rate bounds depend on the measured state) and solved by OSQP with warm
starts at every sample. ``solve_times`` records the CPU time of every solve so that it
can be compared with T (median and max).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.sparse as sp

from controllers.errors import DesignError
from controllers.linear_plant import LinearPlant
from controllers.lqr import design_lqr, discretize

__all__ = ["LinearMPC", "design_mpc"]


class LinearMPC:
    """Receding-horizon constrained MPC on the pressure commands (controller protocol).

    Build with :func:`design_mpc`. ``__call__(t, y)`` takes the measured states (names
    ``measurements``) and returns the absolute input vector.
    """

    kind = "mpc"

    def __init__(self, *, name: str, x_op, u_op, controlled: Sequence[int],
                 measurements: Sequence[str], input_names: Sequence[str], sample_time: float,
                 F: np.ndarray, H: np.ndarray, Acon: np.ndarray, lb0: np.ndarray,
                 ub0: np.ndarray, G_rate: np.ndarray, n_range: int, u_scale: np.ndarray,
                 n_moves: int, K_lqr: np.ndarray, design: dict[str, Any],
                 tolerance: float = 1e-5, time_limit: float | None = None) -> None:
        import osqp

        self.name = name
        self.x_op = np.asarray(x_op, float)
        self.u_op = np.asarray(u_op, float)
        self.controlled = tuple(int(i) for i in controlled)
        self.measurements = tuple(measurements)
        self.input_names = tuple(input_names)
        self.sample_time = float(sample_time)
        self.F, self.H, self.Acon = F, H, Acon
        self.lb0, self.ub0, self.G_rate, self.n_range = lb0, ub0, G_rate, n_range
        self.u_scale = u_scale
        self.n_moves = n_moves
        self.K = K_lqr  # the unconstrained MPC law du = -K dx (linear analysis)
        self.design_info = design
        self.tolerance = float(tolerance)
        self.time_limit = None if time_limit is None else float(time_limit)
        self._osqp = osqp
        self._setup()
        self.solve_times: list[float] = []
        self.status_counts: dict[str, int] = {}

    def _setup(self) -> None:
        self._solver = self._osqp.OSQP()
        self._solver.setup(P=sp.csc_matrix(np.triu(self.H)), q=np.zeros(self.H.shape[0]),
                           A=sp.csc_matrix(self.Acon), l=self.lb0.copy(), u=self.ub0.copy(),
                           verbose=False, warm_starting=True, polishing=False,
                           eps_abs=self.tolerance, eps_rel=self.tolerance, max_iter=400,
                           check_termination=10, adaptive_rho=True,
                           # a real-time controller takes the best iterate at its deadline
                           **({} if self.time_limit is None
                              else {"time_limit": self.time_limit}))

    def reset(self) -> None:
        """Forget warm starts and timings."""
        self._setup()
        self.solve_times = []
        self.status_counts = {}

    def first_move(self, dx: np.ndarray) -> np.ndarray:
        """Optimal first input deviation (SI) for the state deviation ``dx``."""
        q = self.F @ dx
        off = self.G_rate @ dx
        lb, ub = self.lb0.copy(), self.ub0.copy()
        nr = self.n_range
        lb[nr:] += off
        ub[nr:] += off
        t0 = time.process_time()
        self._solver.update(q=q, l=lb, u=ub)
        res = self._solver.solve(raise_error=False)
        self.solve_times.append(time.process_time() - t0)
        st = str(res.info.status)
        self.status_counts[st] = self.status_counts.get(st, 0) + 1
        v = res.x
        m = len(self.controlled)
        if v is None or not np.all(np.isfinite(v)):
            du = -self.K @ dx  # no solution: the unconstrained law, clipped by the plant
        else:
            du = v[:m] * self.u_scale
        return du

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """Absolute input for the measured states ``y``."""
        dx = np.asarray(y, float) - self.x_op
        u = self.u_op.copy()
        u[list(self.controlled)] += self.first_move(dx)
        return u

    def timing(self) -> dict[str, float]:
        """Solve-time statistics (CPU s) against the sample period."""
        t = np.asarray(self.solve_times)
        if t.size == 0:
            return {"n": 0}
        return {"n": int(t.size), "median_s": float(np.median(t)), "max_s": float(t.max()),
                "p99_s": float(np.quantile(t, 0.99)), "sample_time_s": self.sample_time,
                "median_over_period": float(np.median(t) / self.sample_time),
                "max_over_period": float(t.max() / self.sample_time)}

    @classmethod
    def from_dict(cls, d: dict[str, Any], design: dict[str, Any] | None = None) -> LinearMPC:
        """Rebuild from :meth:`to_dict` (an export): the same QP, the same moves."""
        arr = {k: np.asarray(d[k], float) for k in ("H", "F", "A", "lb0", "ub0", "G_rate",
                                                    "u_scale", "K_unconstrained")}
        m = len(d["controlled"])
        return cls(name=d["name"], x_op=d["x_op"], u_op=d["u_op"], controlled=d["controlled"],
                   measurements=d["measurements"], input_names=d["input_names"],
                   sample_time=d["sample_time"], F=arr["F"], H=arr["H"], Acon=arr["A"],
                   lb0=arr["lb0"], ub0=arr["ub0"], G_rate=arr["G_rate"],
                   n_range=int(d["n_range"]), u_scale=arr["u_scale"],
                   n_moves=int(d["n_range"]) // max(m, 1), K_lqr=arr["K_unconstrained"],
                   design=dict(design or {}), tolerance=float(d.get("tolerance", 1e-5)),
                   time_limit=d.get("time_limit"))

    def to_dict(self) -> dict[str, Any]:
        """Numeric content: the condensed QP (export; solve it with any QP solver)."""
        return {"kind": self.kind, "name": self.name, "sample_time": self.sample_time,
                "x_op": self.x_op.tolist(), "u_op": self.u_op.tolist(),
                "controlled": list(self.controlled), "measurements": list(self.measurements),
                "input_names": list(self.input_names), "H": self.H.tolist(),
                "F": self.F.tolist(), "A": self.Acon.tolist(), "lb0": self.lb0.tolist(),
                "ub0": self.ub0.tolist(), "G_rate": self.G_rate.tolist(),
                "n_range": self.n_range, "u_scale": self.u_scale.tolist(),
                "K_unconstrained": self.K.tolist(), "tolerance": self.tolerance,
                "time_limit": self.time_limit,
                "qp": "min 1/2 v'Hv + (F dx)'v s.t. lb0 + [0; G_rate dx] <= A v <= ub0 + "
                      "[0; G_rate dx]; du = u_scale * v[:m]"}


def design_mpc(plant: LinearPlant, inputs: str | Sequence[str] = "pressure", *,
               sample_time: float = 1e-3, horizon: int = 60, block: int = 5,
               rel: float = 10.0, p_max: float | None = None, rate_band: float | None = None,
               tolerance: float = 1e-5, time_limit: float | None = None,
               name: str | None = None) -> LinearMPC:
    """Design the constrained MPC on the pressure commands at ``plant``'s operating point.

    Parameters
    ----------
    plant : LinearPlant
        Linearised actuated plant with pressure inputs ``p_cmd*`` and cylinder states
        ``p_cyl*`` (actuation ``pressure``, ``both`` or ``*-individual``).
    inputs : str or sequence of str
        Controlled inputs (default every pressure command).
    sample_time : float
        Controller sample period T (s).
    horizon : int
        Prediction horizon N (samples).
    block : int
        Samples per held move (N must be a multiple).
    rel : float
        Bryson factor of the LQR weights (as :func:`controllers.lqr.design_lqr`).
    p_max : float, optional
        Upper pressure limit (Pa); default the plant's cylinder limit.
    rate_band : float, optional
        Largest |p_cmd - p_cyl| (Pa); default T_p dp_max of the plant's cylinder.
    tolerance : float
        OSQP's absolute and relative tolerance (on the QP in the inputs' Bryson units),
        in (0, 0.1]: a coarser one trades move accuracy for solve time.
    time_limit : float, optional
        OSQP's time limit per solve (s, wall), e.g. 0.7 of the sample period: at the
        deadline the current iterate is applied (status "run time limit reached"); the
        valve's own limits still clip it. None: no limit.

    Raises
    ------
    DesignError
        If the plant has no pressure inputs or the horizon is not a multiple of block.
    """
    if horizon < block or horizon % block:
        raise DesignError(f"horizon = {horizon} samples must be a positive multiple of "
                          f"block = {block}")
    if not 0.0 < tolerance <= 0.1:
        raise DesignError(f"tolerance = {tolerance!r} must be in (0, 0.1]")
    if time_limit is not None and not 0.0 < time_limit <= 1.0:
        raise DesignError(f"time_limit = {time_limit!r} s must be in (0, 1] or None")
    lqr = design_lqr(plant, inputs, sample_time=sample_time, rel=rel, margins=False)
    ctl = list(lqr.controlled)
    names_u = [plant.input_names[i] for i in ctl]
    if not all(n.startswith("p_cmd") for n in names_u):
        raise DesignError(f"design_mpc constrains pressure commands; inputs {names_u} are "
                          "not all p_cmd*")
    cyl_states = [plant.state_names.index(n.replace("p_cmd", "p_cyl")) for n in names_u]
    act = plant.model.info.actuators
    cyl = act.cylinder if act is not None else None
    if p_max is None or rate_band is None:
        from plant.actuators import PneumaticCylinder

        c = cyl if isinstance(cyl, PneumaticCylinder) else PneumaticCylinder()
        p_max = c.p_max if p_max is None else p_max
        rate_band = c.T_p * c.dp_max if rate_band is None else rate_band
    A, B = np.asarray(plant.sys.A), np.asarray(plant.sys.B)[:, ctl]
    Ad, Bd = discretize(A, B, sample_time)
    n, m = Bd.shape
    Q, R = lqr.design_info["Q"], lqr.design_info["R"]
    P = np.asarray(lqr.design_info["result"].S)
    su = np.sqrt(1.0 / np.diag(R))         # Bryson input scales (Pa)
    N, nb = horizon, horizon // block
    # x_k = Ad^k x0 + sum_j Ad^(k-1-j) Bd u_j, u_j = S_u v_{j // block}
    Phi = np.zeros((N * n, n))
    Gam = np.zeros((N * n, nb * m))
    Ak = np.eye(n)
    pows = [np.eye(n)]
    for _ in range(N):
        pows.append(Ad @ pows[-1])
    for k in range(1, N + 1):
        Ak = pows[k]
        Phi[(k - 1) * n:k * n] = Ak
        for j in range(k):
            blk = j // block
            Gam[(k - 1) * n:k * n, blk * m:(blk + 1) * m] += pows[k - 1 - j] @ Bd * su
    Qbar = np.kron(np.eye(N), Q)
    Qbar[-n:, -n:] = P
    Mu = np.kron(np.eye(nb), np.diag(su))
    Rbar = block * Mu.T @ np.kron(np.eye(nb), R) @ Mu
    H = Gam.T @ Qbar @ Gam + Rbar
    H = 0.5 * (H + H.T)
    F = Gam.T @ Qbar @ Phi
    # constraints: range on every move; rate at the start of every block
    u_op = plant.op.u[ctl]
    Arange = np.eye(nb * m)
    lb_r = np.tile((0.0 - u_op) / su, nb)
    ub_r = np.tile((p_max - u_op) / su, nb)
    E = np.zeros((m, n))
    E[np.arange(m), cyl_states] = 1.0
    Arate = np.zeros((nb * m, nb * m))
    G = np.zeros((nb * m, n))
    for b in range(nb):
        k = b * block                       # dp_cyl at step k: E x_k
        rows = slice(b * m, (b + 1) * m)
        Arate[rows, b * m:(b + 1) * m] = np.diag(su)
        if k == 0:
            G[rows] = E
        else:
            Arate[rows] -= E @ Gam[(k - 1) * n:k * n]
            G[rows] = E @ Phi[(k - 1) * n:k * n]
    # scale the rate rows to bar-like units
    rs = 1.0 / rate_band
    Acon = np.vstack([Arange, Arate * rs])
    lb0 = np.concatenate([lb_r, np.full(nb * m, -1.0)])
    ub0 = np.concatenate([ub_r, np.full(nb * m, 1.0)])
    design = {
        "type": "mpc", "horizon": N, "block": block, "sample_time": sample_time,
        "controlled_inputs": names_u, "p_max_Pa": float(p_max), "rate_band_Pa": float(rate_band),
        "qp_variables": nb * m, "qp_constraints": int(Acon.shape[0]), "solver": "osqp",
        "bryson_rel": rel, "plant": plant.meta, "operating_point": plant.operating_point_dict(),
    }
    # the unconstrained MPC law (first move of the unconstrained QP): linear analysis
    K_unc = np.linalg.solve(H, F)[:m] * su[:, None]
    design["lqr_gain_difference_rel"] = float(np.linalg.norm(K_unc - lqr.K)
                                             / np.linalg.norm(lqr.K))
    return LinearMPC(name=name or "mpc-pressure", x_op=plant.op.x, u_op=plant.op.u,
                     controlled=ctl, measurements=plant.state_names,
                     input_names=plant.input_names, sample_time=sample_time, F=F, H=H,
                     Acon=Acon, lb0=lb0, ub0=ub0, G_rate=G * rs, n_range=nb * m,
                     u_scale=su, n_moves=nb, K_lqr=K_unc, design=design, tolerance=tolerance,
                     time_limit=time_limit)
