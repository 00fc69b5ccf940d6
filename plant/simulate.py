"""Time integration of any :class:`~plant.symbolic.SymbolicModel`.

One engine for open-loop runs (input schedules such as the thesis' voltage step at
0.3 s, Fig. 4.5), parameter schedules (the vehicle speed ``v(t)`` of a braking run; with
``friction_law="fit"`` the friction coefficient follows mu(v) of (2.3) by itself because
it is a function of ``v`` in the model), events and closed loops through the controller
protocol of :mod:`plant.control_protocol`.

Integrator choice (measured with ``python experiments/benchmarks/simulate.py
--integrators``): 10 s of the Table 4.1 single model from rest into the limit cycle,
rtol 1e-8, atol 1e-10, 20 001 output points, 2 cores (a second run on the loaded
machine gave 0.061 / 0.067 / 4.7 / 12.6 / 68.5 s, same ranking):

==========================================  ==========  ==============================
integrator                                  wall (s)    half p-p of alpha (rad)
==========================================  ==========  ==============================
casadi CVODES (BDF, AD Jacobian)            0.05        0.0245363
casadi IDAS                                 0.06        0.0245364
scipy LSODA + casadi f and Jacobian         2.1         0.0245364
scipy BDF + casadi f and Jacobian           6.0         0.0245364
scipy Radau + casadi f and Jacobian         21.8        0.0245364
==========================================  ==========  ==============================

All agree to 5e-7 relative on the limit-cycle amplitude; CVODES is 40x faster than the
best scipy method because the whole Newton/BDF loop stays in compiled code (scipy calls
back into Python for every right-hand side). CVODES is therefore the adaptive
integrator; its forward sensitivities also give the monodromy matrix of
:mod:`plant.limit_cycle`. The default ``method="auto"`` runs open-loop simulations of
models that are not stiff with the compiled fixed-step RK4 loop instead (h = 0.1 ms,
safeguard :data:`AUTO_RHO_H`): measured 1.4–2.1x faster than CVODES at rtol 1e-8 and
100–1000x more accurate (docs/timedomain.md "Decisions",
``experiments/benchmarks/integrator_default.py``).
The scipy path (``method="LSODA"|"BDF"|"Radau"``) remains for continuous controllers
written in Python (they cannot live inside CVODES) and for cross-checks.

Time scaling: every integrator here runs on tau in [0, 1] with t = t0 + T tau and
xdot = T f(x, u(t), p(t)); (t0, T) are integrator parameters, so one compiled
integrator serves sample intervals of any length, event refinement and the shooting
method (where T is an unknown).

Closed loop: a controller with ``sample_time`` dt is sampled at t_k = k dt and its
output held (zero-order hold) while the plant is integrated over the sample interval;
a controller with ``sample_time is None`` is a continuous static law evaluated inside
the right-hand side (scipy path). A controller's measurements must not feed through
the input directly (D = 0 for them), otherwise the loop is algebraic; this is checked.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from plant.atomic_io import atomic_target
from plant.control_protocol import Controller
from plant.errors import ModelError, ParameterError, SimulationError, unknown_choice
from plant.params import FIELD_SPECS, BrakeParams
from plant.progress import ProgressFn, report
from plant.schedules import Schedule
from plant.symbolic import PARAM_NAMES, SymbolicModel, pack_params
from plant.validation import check_memory

__all__ = [
    "FIXED_METHODS",
    "SCIPY_METHODS",
    "Event",
    "SimResult",
    "Simulator",
    "TimeScaledDae",
    "simulate",
]

SCIPY_METHODS = ("LSODA", "BDF", "Radau")
"""scipy ``solve_ivp`` methods accepted as ``method`` (with the casadi-compiled f, J)."""

FIXED_METHODS = ("trapezoidal", "rk4")
"""Fixed-step methods (:mod:`plant.fixed_step`, compiled; substep ``h``)."""

AUTO_RHO_H = 0.2
"""``method="auto"`` runs an open-loop simulation with compiled RK4 while
ρ(df/dx) · h <= this value (ρ the spectral radius of the Jacobian) at the start, at
every tenth of the run and at its end; else (stiff models such as the four-magnet
frame, or a run whose Jacobian grows) with CVODES. At 0.2 RK4 is far inside its
stability region (|λ h| <= 2.78 on the real axis) and its error per step,
~(λ h)^5 / 120 relative, is below 3e-6 for the fastest mode."""


@dataclass(frozen=True)
class Event:
    """A zero crossing of a scalar function of the trajectory.

    Attributes
    ----------
    name : str
        Name reported in :attr:`SimResult.events`.
    fn : callable
        ``fn(t, x, y) -> float`` with time (s), state vector and the output dict.
    terminal : bool
        Stop the simulation at the event.
    direction : {-1, 0, 1}
        Only crossings from below (1), from above (-1) or both (0).

    Notes
    -----
    Crossings are detected on the output grid and located by bisection with the inputs
    held at their value of the preceding sample (exact for open loop between schedule
    breakpoints and for sampled controllers; for a continuous controller the located
    time is accurate to the change of its output over one output interval).
    """

    name: str
    fn: Callable[[float, np.ndarray, dict[str, float]], float]
    terminal: bool = False
    direction: int = 0


class TimeScaledDae:
    """The model's right-hand side on tau in [0, 1] with schedules built in.

    Integrator parameters are ``q = [t0, T, u_hold, p]``: start time, interval length,
    the held inputs (used for every input without a schedule) and the packed
    parameters (replaced by their schedule where one is given).

    Parameters
    ----------
    model : SymbolicModel
        The model.
    inputs : mapping of str to Schedule, optional
        Input schedules by input name.
    param_schedules : mapping of str to Schedule, optional
        Parameter schedules by parameter name (:data:`plant.symbolic.PARAM_NAMES`).
    """

    def __init__(self, model: SymbolicModel, inputs: Mapping[str, Schedule] | None = None,
                 param_schedules: Mapping[str, Schedule] | None = None) -> None:
        self.model = model
        self.inputs = dict(inputs or {})
        self.param_schedules = dict(param_schedules or {})
        for name in self.inputs:
            if name not in model.input_names:
                raise ModelError(f"input {name!r} is not an input of model {model.name!r}; "
                                 f"expected one of {', '.join(model.input_names)}")
        for name in self.param_schedules:
            if name not in PARAM_NAMES:
                raise ParameterError(f"parameter {name!r} cannot be scheduled: unknown; "
                                     f"expected one of {', '.join(PARAM_NAMES)}")
        n_u, n_p = model.n_inputs, int(model.p.numel())
        self.n_q = 2 + n_u + n_p
        q = ca.SX.sym("q", self.n_q)
        tau = ca.SX.sym("tau")
        t = q[0] + q[1] * tau
        u_eff = ca.vertcat(*[
            self.inputs[nm].expr(t) if nm in self.inputs else q[2 + k]
            for k, nm in enumerate(model.input_names)
        ])
        p_eff = ca.vertcat(*[
            self.param_schedules[nm].expr(t) if nm in self.param_schedules else q[2 + n_u + k]
            for k, nm in enumerate(PARAM_NAMES)
        ])
        x = model.x
        f_sub = ca.substitute(model.xdot, ca.vertcat(model.u, model.p), ca.vertcat(u_eff, p_eff))
        self.tau, self.q, self.t_expr = tau, q, t
        self.u_eff, self.p_eff = u_eff, p_eff
        self.ode = q[1] * f_sub
        self.dae = {"x": x, "p": q, "t": tau, "ode": self.ode}

    def quad_dae(self, quad: ca.SX) -> dict:
        """The DAE dict with ``T * quad(x, u, p)`` as quadrature (e.g. power terms)."""
        m = self.model
        qexpr = ca.substitute(quad, ca.vertcat(m.u, m.p), ca.vertcat(self.u_eff, self.p_eff))
        return {**self.dae, "quad": self.q[1] * qexpr}

    def pack_q(self, t0: float, T: float, u_hold: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Numeric integrator parameters."""
        return np.r_[t0, T, np.atleast_1d(u_hold), p]

    def u_at(self, t: np.ndarray, u_hold: np.ndarray) -> np.ndarray:
        """Inputs at times ``t`` (n_t x n_u)."""
        t = np.atleast_1d(t)
        cols = [np.broadcast_to(self.inputs[nm](t), t.shape) if nm in self.inputs
                else np.full(t.shape, float(u_hold[k]))
                for k, nm in enumerate(self.model.input_names)]
        return np.column_stack(cols)

    def p_at(self, t: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Packed parameters at times ``t`` (n_t x n_p)."""
        t = np.atleast_1d(t)
        out = np.tile(p, (t.size, 1))
        for k, nm in enumerate(PARAM_NAMES):
            if nm in self.param_schedules:
                out[:, k] = self.param_schedules[nm](t)
        return out

    def breakpoints(self) -> list[float]:
        """All schedule breakpoints (s)."""
        bps: set[float] = set()
        for s in (*self.inputs.values(), *self.param_schedules.values()):
            bps.update(s.breakpoints)
        return sorted(bps)


def _cvodes_opts(rtol: float, atol: float, extra: Mapping | None = None) -> dict:
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 200_000,
            "disable_internal_warnings": True, "show_eval_warnings": False}
    opts.update(extra or {})
    return opts


@dataclass
class SimResult:
    """Time histories of a simulation.

    Attributes
    ----------
    model_name : str
        The model.
    t : numpy.ndarray
        Times (s), shape (n,).
    x : numpy.ndarray
        States, shape (n, n_x).
    u : numpy.ndarray
        Inputs, shape (n, n_u).
    y_data : numpy.ndarray or None
        All model outputs (forces, currents, power terms ...), shape (n, n_y); ``None``
        until first used (then computed by ``y_fn``), see :attr:`y`.
    state_names, input_names, output_names : tuple of str
        Column names.
    units : dict of str to str
        SI unit of every column name (and of scheduled parameters).
    params : dict of str to numpy.ndarray
        Scheduled parameters' time histories (e.g. ``v``).
    events : list of (str, float)
        Events that occurred (name, time in s).
    info : dict
        Integrator, tolerances, wall time, number of segments.
    """

    model_name: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y_data: np.ndarray | None
    state_names: tuple[str, ...]
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    units: dict[str, str]
    params: dict[str, np.ndarray] = field(default_factory=dict)
    events: list[tuple[str, float]] = field(default_factory=list)
    info: dict = field(default_factory=dict)
    y_fn: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray] | None = \
        field(default=None, repr=False)
    col_fn: Callable[..., np.ndarray] | None = field(default=None, repr=False)
    _cols: dict = field(default_factory=dict, init=False, repr=False)

    @property
    def y(self) -> np.ndarray:
        """All outputs (n, n_y), evaluated on first access (a run that only needs the
        states does not pay for the 20-40 outputs)."""
        if self.y_data is None:
            if self.y_fn is None:
                raise ValueError("this result has no outputs")
            self.y_data = self.y_fn(self.t, self.x, self.u)
        return self.y_data

    @property
    def columns(self) -> tuple[str, ...]:
        """Every named column: t, states, inputs, outputs, scheduled parameters."""
        return ("t", *self.state_names, *self.input_names, *self.output_names, *self.params)

    def __getitem__(self, name: str) -> np.ndarray:
        """Time history of a state, input, output or scheduled parameter by name."""
        if name == "t":
            return self.t
        if name in self.state_names:
            return self.x[:, self.state_names.index(name)]
        if name in self.input_names:
            return self.u[:, self.input_names.index(name)]
        if name in self.output_names:
            if self.y_data is None and self.col_fn is not None:
                # one output without evaluating all of them
                if name not in self._cols:
                    self._cols[name] = self.col_fn(name, self.t, self.x, self.u)
                return self._cols[name]
            return self.y[:, self.output_names.index(name)]
        if name in self.params:
            return self.params[name]
        raise KeyError(f"{name!r} is not a column of this result; available: "
                       f"{', '.join(self.columns)}")

    def window(self, t_start: float, t_end: float = np.inf) -> SimResult:
        """The part of the result with ``t_start <= t <= t_end``."""
        k = (self.t >= t_start) & (self.t <= t_end)
        return SimResult(
            self.model_name, self.t[k], self.x[k], self.u[k],
            None if self.y_data is None and self.y_fn is not None else self.y[k],
            self.state_names, self.input_names, self.output_names, self.units,
            {n: v[k] for n, v in self.params.items()},
            [e for e in self.events if t_start <= e[1] <= t_end], dict(self.info), self.y_fn,
            self.col_fn,
        )

    def matrix(self, names: Sequence[str] | None = None) -> tuple[list[str], np.ndarray]:
        """Columns ``names`` (default: all) stacked as an (n, k) array."""
        names = list(names or self.columns)
        return names, np.column_stack([self[n] for n in names])

    def save_csv(self, path: str | Path, names: Sequence[str] | None = None) -> Path:
        """Write the columns (default all) to CSV atomically; header ``name [unit]``."""
        names, data = self.matrix(names)
        header = ",".join(f"{n} [{self.units.get(n, 's' if n == 't' else '')}]" for n in names)
        with atomic_target(path) as tmp:
            np.savetxt(tmp, data, delimiter=",", header=header, comments="", fmt="%.10g")
        return Path(path)

    def save_npz(self, path: str | Path) -> Path:
        """Write every column and the units to a compressed NPZ file atomically."""
        names, data = self.matrix()
        with atomic_target(path) as tmp:
            with open(tmp, "wb") as fh:
                np.savez_compressed(
                    fh, names=np.array(names), data=data,
                    units=np.array([self.units.get(n, "s" if n == "t" else "") for n in names]),
                    model=np.array(self.model_name),
                )
        return Path(path)


class Simulator:
    """Integrates one model with fixed schedules, reusable for many runs.

    Every method has a work budget: CVODES/IDAS at most ``max_num_steps`` = 200 000
    internal steps per segment, the scipy methods at most :attr:`max_rhs_evals`
    right-hand-side evaluations per run; a run that exceeds it, or an integrator
    failure, raises :class:`~plant.errors.SimulationError` with the time reached and
    the state there.

    Parameters
    ----------
    model : SymbolicModel
        The model.
    params : BrakeParams
        Parameters (scheduled ones are overridden by their schedules).
    inputs : mapping of str to float or Schedule, optional
        Input values or schedules by name; inputs not given are held at their nominal
        value (``u_src`` from ``params``).
    param_schedules : mapping of str to Schedule, optional
        Time-varying parameters, e.g. ``{"v": ramp_to_zero(...)}``.
    rtol, atol : float
        Relative and absolute integration tolerances (error control of CVODES / scipy).
    method : str
        ``"auto"`` (default): compiled RK4 with substep ``h`` for open-loop runs of
        non-stiff models (the safeguard :data:`AUTO_RHO_H`), CVODES otherwise (closed
        loops, stiff models); ``"cvodes"``, ``"idas"``, one of :data:`SCIPY_METHODS` or
        of :data:`FIXED_METHODS` (open loop or sampled controllers; ``trapezoidal`` is
        the four-magnet frame's fast integrator, docs/frame.md "Speed"). The choice of
        the default is measured in docs/timedomain.md ("Integrator").
    h : float
        Largest substep (s) of the fixed-step methods.
    """

    def __init__(self, model: SymbolicModel, params: BrakeParams, *,
                 inputs: Mapping[str, float | Schedule] | None = None,
                 param_schedules: Mapping[str, Schedule] | None = None,
                 rtol: float = 1e-8, atol: float = 1e-10, method: str = "auto",
                 h: float = 1e-4) -> None:
        if method not in ("auto", "cvodes", "idas", *SCIPY_METHODS, *FIXED_METHODS):
            raise unknown_choice("integration method", method,
                                 ("auto", "cvodes", "idas", *SCIPY_METHODS, *FIXED_METHODS))
        if not h > 0:
            raise ParameterError(f"substep h must be > 0 (got {h})")
        self.h = float(h)
        if not (0 < rtol < 1 and atol > 0):
            raise ParameterError(f"tolerances must satisfy 0 < rtol < 1, atol > 0 "
                                 f"(got rtol={rtol}, atol={atol})")
        self.model, self.params = model, params
        self.max_rhs_evals = 250_000  # ~6x a nominal 10 s LSODA run of the single model
        self.p = pack_params(params)
        self.rtol, self.atol, self.method = rtol, atol, method
        self.auto_choice: dict | None = None  # what method="auto" chose in the last run
        u_hold = np.atleast_1d(np.asarray(params.u_src, dtype=float))
        if u_hold.size != model.n_inputs:
            u_hold = np.zeros(model.n_inputs)
        sched: dict[str, Schedule] = {}
        for name, val in (inputs or {}).items():
            if isinstance(val, Schedule):
                sched[name] = val
            else:
                if name not in model.input_names:
                    raise ModelError(f"input {name!r} is not an input of model "
                                     f"{model.name!r}; expected {', '.join(model.input_names)}")
                u_hold[model.input_names.index(name)] = float(val)
        self.u_hold = u_hold
        self.dae = TimeScaledDae(model, sched, param_schedules)
        self._step: ca.Function | None = None
        self._h_t: ca.Function | None = None
        self._h_map: dict = {}
        self._y_cache: tuple | None = None

    # --- compiled pieces ----------------------------------------------------------------
    def integrator(self, grid: ArrayLike | None = None, quad: ca.SX | None = None,
                   opts: Mapping | None = None) -> ca.Function:
        """A casadi integrator of the time-scaled DAE on ``grid`` (tau values in (0, 1])."""
        dae = self.dae.dae if quad is None else self.dae.quad_dae(quad)
        method = self.method if self.method in ("cvodes", "idas") else "cvodes"
        tgrid = [1.0] if grid is None else np.asarray(grid, float).ravel().tolist()
        return ca.integrator("sim", method, dae, 0.0, tgrid,
                             _cvodes_opts(self.rtol, self.atol, opts))

    @property
    def step(self) -> ca.Function:
        """Integrator over one interval ``[t0, t0 + T]`` (tau 0 -> 1)."""
        if self._step is None:
            self._step = self.integrator()
        return self._step

    def advance(self, x0, t0: float, T: float, u_hold=None) -> np.ndarray:
        """State after integrating from ``x0`` at ``t0`` over ``T`` seconds."""
        u = self.u_hold if u_hold is None else np.atleast_1d(u_hold)
        r = self.step(x0=x0, p=self.dae.pack_q(t0, T, u, self.p))
        return r["xf"].full().ravel()

    @property
    def output_fn(self) -> ca.Function:
        """``(x, u, t) -> y`` with this run's parameters folded in as constants and the
        scheduled ones as expressions of ``t`` (small, fast to evaluate on a grid)."""
        if self._h_t is None:
            m = self.model
            t = ca.SX.sym("t")
            p_t = ca.vertcat(*[
                self.dae.param_schedules[nm].expr(t) if nm in self.dae.param_schedules
                else ca.SX(float(self.p[k])) for k, nm in enumerate(PARAM_NAMES)
            ])
            y = ca.substitute(m.y, m.p, p_t)
            self._h_t = ca.Function("h_t", [m.x, m.u, t], [y])
        return self._h_t

    def output_column(self, name: str, t: np.ndarray, x: np.ndarray, u: np.ndarray
                      ) -> np.ndarray:
        """One output on a trajectory (n,), evaluated alone."""
        key = ("col", name)
        if key not in self._h_map:
            m = self.model
            k = m.output_index([name])[0]
            h = self.output_fn
            x_s, u_s, t_s = (ca.SX.sym(nm, *h.size_in(i)) for i, nm in
                             enumerate(("x", "u", "t")))
            self._h_map[key] = ca.Function("h_col", [x_s, u_s, t_s],
                                           [h(x_s, u_s, t_s)[k]])
        t = np.atleast_1d(np.asarray(t, dtype=float))
        Y = self._outputs_compiled(t, x, u)
        if Y is not None:
            return Y[:, self.model.output_index([name])[0]].copy()
        return self._h_map[key](np.atleast_2d(x).T, np.atleast_2d(u).T,
                                t[None, :]).full().ravel()

    def _outputs_compiled(self, t: np.ndarray, x: np.ndarray, u: np.ndarray
                          ) -> np.ndarray | None:
        """All outputs (n x n_y) from the compiled output function of the model (one C
        loop over the rows, parameters per row from the schedules), or None without a
        compiler. The last trajectory's outputs are kept, so the columns of one result
        cost one evaluation."""
        from plant.fixed_step import kernels

        kern = kernels(self.model)
        if not kern.has_compiled_outputs:
            return None
        hit = self._y_cache
        if hit is not None and hit[0] is x and hit[1] is u and np.array_equal(hit[2], t):
            return hit[3]
        X = np.ascontiguousarray(np.atleast_2d(x), dtype=float)
        U = np.ascontiguousarray(np.atleast_2d(u), dtype=float)
        if U.shape[0] != X.shape[0]:
            U = np.ascontiguousarray(np.broadcast_to(U, (X.shape[0], U.shape[1])))
        P = np.ascontiguousarray(self.dae.p_at(t, self.p))
        Y = kern.h(X, U, P)
        self._y_cache = (x, u, t.copy(), Y)
        return Y

    def outputs(self, t: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """All outputs on a trajectory (n x n_y), with scheduled parameters applied."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = t.size
        if n == 0:
            return np.zeros((0, len(self.model.outputs)))
        Yc = self._outputs_compiled(t, x, u)
        if Yc is not None:
            return Yc.copy()
        Y = self.output_fn(np.atleast_2d(x).T, np.atleast_2d(u).T, t[None, :]).full()
        return Y.reshape(-1, n).T

    # --- runs ---------------------------------------------------------------------------
    def run(self, t_end: float, x0=None, *, t_start: float = 0.0, dt_out: float = 5e-4,
            controller: Controller | None = None, events: Sequence[Event] = (),
            progress: ProgressFn | None = None) -> SimResult:
        """Simulate from ``t_start`` to ``t_end``.

        Parameters
        ----------
        t_end : float
            End time (s).
        x0 : array, optional
            Initial state (default: rest, all zeros; the thesis starts from rest with
            the voltage switched on at 0.3 s).
        t_start : float
            Start time (s).
        dt_out : float
            Output interval (s); with a sampled controller its sample time is used if
            smaller.
        controller : Controller, optional
            Closed loop through the controller protocol.
        events : sequence of Event
            Zero crossings to detect (located by bisection to 1e-9 s).
        progress : callable, optional
            ``progress(simulated_s, total_s, label)`` (plant/progress.py), at least
            every 1 % of the run on the sampled and segment paths.

        Returns
        -------
        SimResult
        """
        if not (t_end > t_start) or dt_out <= 0:
            raise ParameterError(f"need t_end > t_start and dt_out > 0 (got t_start="
                                 f"{t_start}, t_end={t_end}, dt_out={dt_out})")
        m = self.model
        x0 = np.zeros(m.n_states) if x0 is None else np.asarray(x0, dtype=float).ravel()
        if x0.size != m.n_states:
            raise ParameterError(f"x0 has {x0.size} entries; model {m.name!r} has "
                                 f"{m.n_states} states ({', '.join(m.state_names)})")
        check_memory(f"t_end - t_start = {t_end - t_start:.4g} s / dt_out = {dt_out:.4g} s",
                     (t_end - t_start) / dt_out + 1.0,
                     8.0 * (m.n_states + len(m.output_names) + m.n_inputs + 2),
                     "output samples")
        self._check_standstill(t_start, t_end)
        wall = time.perf_counter()
        if controller is not None:
            controller.reset()
            self._check_feedthrough(controller, x0)
        if self.method in FIXED_METHODS and controller is not None \
                and controller.sample_time is None:
            raise ModelError(f"method {self.method!r} runs open loop or with a sampled "
                             "controller (sample_time > 0); use cvodes for continuous laws")
        self.fixed_stats = None
        auto = self.method == "auto"
        if auto:
            self.method = "cvodes" if controller is not None else \
                self._auto_method(t_start, x0)
        try:
            res = self._run(t_start, t_end, x0, dt_out, controller, events, progress, auto,
                            wall)
        finally:
            if auto:
                self.method = "auto"
        return res

    def _check_standstill(self, t_start: float, t_end: float) -> None:
        """Refuse a run whose speed reaches 0 without the friction regularisation: the
        Coulomb friction direction (3.6)/(3.7) is 0/0 there and no integrator gets past."""
        if "v_eps" in self.dae.param_schedules or self.params.v_eps > 0.0:
            return
        v = self.dae.param_schedules.get("v")
        if v is None:
            v_min, where = float(self.params.v), "v"
        else:  # piecewise constant or linear: the extremes are at breakpoints or ends
            ts = np.array([t_start, t_end, *(t for t in v.times if t_start < t < t_end)])
            v_min, where = float(np.min(np.abs(v(ts)))), "the speed schedule v(t)"
        if v_min <= 0.0:
            raise ParameterError(
                f"{where} reaches 0 m/s with v_eps = 0 m/s: the friction direction "
                "(3.6)/(3.7) is undefined at standstill; set the regularisation v_eps > 0 "
                "(e.g. v_eps = 0.05 m/s) or keep the speed above 0")

    def _run(self, t_start, t_end, x0, dt_out, controller, events, progress, auto, wall):
        if self.method in FIXED_METHODS and controller is None:
            t, x = self._run_fixed(t_start, t_end, x0, dt_out)
            if auto and not self._auto_accepts(t, x):
                self.method = "cvodes"
                self.fixed_stats = None
                t, x = self._run_segments(t_start, t_end, x0, dt_out, progress)
            u = self.dae.u_at(t, self.u_hold)
        elif controller is not None and controller.sample_time is not None:
            t, x, u = self._run_sampled(t_start, t_end, x0, dt_out, controller, progress)
        elif controller is not None or self.method in SCIPY_METHODS:
            t, x, u = self._run_scipy(t_start, t_end, x0, dt_out, controller)
        else:
            t, x = self._run_segments(t_start, t_end, x0, dt_out, progress)
            u = self.dae.u_at(t, self.u_hold)
        report(progress, t_end - t_start, t_end - t_start, f"t = {t_end:.3g} s")
        res = self._result(t, x, u, None)
        if events:
            res = self._apply_events(res, events, controller)
        res.info.update(
            method=self.method if controller is None or controller.sample_time is None
            else f"{self.method} (zero-order hold, dt={controller.sample_time:g} s)",
            rtol=self.rtol, atol=self.atol, wall_s=time.perf_counter() - wall,
        )
        if self.fixed_stats is not None:
            st = self.fixed_stats
            res.info.update(h=self.h, steps=st.steps, f_evals=st.f_evals,
                            jac_evals=st.jac_evals)
        if auto:
            res.info["auto"] = dict(self.auto_choice or {}, chosen=self.method)
        return res

    def _rho(self, t: float, x: np.ndarray) -> float:
        """Spectral radius (1/s) of df/dx at time ``t`` and state ``x``."""
        u = self.dae.u_at(np.array([t]), self.u_hold)[0]
        p = self.dae.p_at(np.array([t]), self.p)[0]
        J = np.asarray(self.model.f_and_dfdx(x, u, p)[1], dtype=float)
        if not np.all(np.isfinite(J)):
            return float("inf")
        return float(np.max(np.abs(np.linalg.eigvals(J)))) if J.size else 0.0

    def _auto_method(self, t_start: float, x0: np.ndarray) -> str:
        """``rk4`` if ρ(df/dx) h <= :data:`AUTO_RHO_H` at the start, else ``cvodes``."""
        rho = self._rho(t_start, x0)
        self.auto_choice = {"rho_h_start": rho * self.h, "limit": AUTO_RHO_H}
        return "rk4" if rho * self.h <= AUTO_RHO_H else "cvodes"

    def _auto_accepts(self, t: np.ndarray, x: np.ndarray) -> bool:
        """The RK4 run stays finite and within the safeguard at every tenth of the run
        and at its end (else ``auto`` redoes the run with CVODES)."""
        if not np.all(np.isfinite(x)):
            self.auto_choice = dict(self.auto_choice or {}, rejected="non-finite state")
            return False
        rows = np.unique(np.linspace(0, t.size - 1, 11).round().astype(int))
        worst = max(self._rho(float(t[k]), x[k]) for k in rows) * self.h
        self.auto_choice = dict(self.auto_choice or {}, rho_h_max=worst)
        if worst > AUTO_RHO_H:
            self.auto_choice["rejected"] = f"rho*h = {worst:.3g} > {AUTO_RHO_H}"
            return False
        return True

    def _result(self, t, x, u, y) -> SimResult:
        m = self.model
        units = dict(m.units)
        params = {}
        if self.dae.param_schedules:
            P = self.dae.p_at(t, self.p)
            for nm in self.dae.param_schedules:
                params[nm] = P[:, PARAM_NAMES.index(nm)]
                units[nm] = FIELD_SPECS[nm].unit if nm in FIELD_SPECS else "-"
        return SimResult(m.name, t, x, u, y, m.state_names, m.input_names, m.output_names,
                         units, params, y_fn=self.outputs, col_fn=self.output_column)

    def _grid(self, t_start: float, t_end: float, dt: float) -> np.ndarray:
        n = int(np.floor((t_end - t_start) / dt + 1e-9))
        t = t_start + dt * np.arange(n + 1)
        if t_end - t[-1] > 1e-12:
            t = np.r_[t, t_end]
        return t

    def _run_segments(self, t_start, t_end, x0, dt_out, progress=None):
        t_out = self._grid(t_start, t_end, dt_out)
        cuts = [b for b in self.dae.breakpoints() if t_start < b < t_end]
        edges = [t_start, *cuts, t_end]
        xs = [x0[None, :]]
        x = x0
        for a, b in itertools.pairwise(edges):
            local = t_out[(t_out > a + 1e-12) & (t_out < b - 1e-12)]
            taus = np.r_[(local - a) / (b - a), 1.0]
            F = self.integrator(taus)
            try:
                r = F(x0=x, p=self.dae.pack_q(a, b - a, self.u_hold, self.p))
            except RuntimeError as exc:
                raise self._failure(a, b, x, exc) from None
            X = r["xf"].full().T
            if not np.isfinite(X).all():
                k = int(np.flatnonzero(~np.isfinite(X).all(axis=1))[0])
                t_bad = a + (b - a) * taus[k]
                raise SimulationError(f"{self.method} produced non-finite states",
                                      t_bad, dict(zip(self.model.state_names,
                                                      (X[k - 1] if k else x).tolist())))
            x = X[-1]
            keep = X[:-1] if not np.any(np.abs(t_out - b) < 1e-12) else X
            xs.append(keep)
            report(progress, b - t_start, t_end - t_start, f"t = {b:.3g} s")
        t_all = np.concatenate([
            [t_start],
            *[np.r_[t_out[(t_out > a + 1e-12) & (t_out < b - 1e-12)],
                    [b] if np.any(np.abs(t_out - b) < 1e-12) else []]
              for a, b in itertools.pairwise(edges)],
        ])
        return t_all, np.vstack(xs)

    def _run_fixed(self, t_start, t_end, x0, dt_out):
        from plant.fixed_step import integrate

        t_out = self._grid(t_start, t_end, dt_out)
        dae = self.dae
        X, stats = integrate(
            self.model, x0, t_out, lambda t: dae.u_at(t, self.u_hold),
            lambda t: dae.p_at(t, self.p), breakpoints=dae.breakpoints(), h=self.h,
            method=self.method, rtol=self.rtol, atol=self.atol)
        self.fixed_stats = stats
        return t_out, X

    def _failure(self, a: float, b: float, x: np.ndarray, exc: Exception) -> SimulationError:
        """Locate where the integrator failed on [a, b] from ``x`` (for the message).

        Re-integrates the segment in 64 pieces; the error names the last time reached,
        the state there and the integrator's own reason.
        """
        reason = _casadi_reason(exc)
        t_ok, x_ok = a, np.asarray(x, dtype=float)
        edges = np.linspace(a, b, 65)
        for c0, c1 in itertools.pairwise(edges):
            try:
                x_new = self.advance(x_ok, c0, c1 - c0)
            except RuntimeError as inner:
                reason = _casadi_reason(inner) or reason
                break
            if not np.isfinite(x_new).all():
                break
            t_ok, x_ok = c1, x_new
        return SimulationError(f"integrator {self.method} failed ({reason}); last time "
                               f"reached", t_ok, dict(zip(self.model.state_names,
                                                          x_ok.tolist())))

    def _measure(self, controller, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        names = tuple(controller.measurements)
        if not names:
            return np.zeros(0)
        key = ("meas", names)
        if key not in self._h_map:
            st = [n for n in names if n in self.model.state_names]
            if st and len(st) == len(names):
                idx = [self.model.state_names.index(n) for n in names]
                self._h_map[key] = lambda x, u, p, idx=idx: np.asarray(x)[idx]
            else:
                fn = self.model.output_fn([n for n in names])
                self._h_map[key] = lambda x, u, p, fn=fn: np.asarray(fn(x, u, p)).ravel()
        p_t = self.dae.p_at(np.array([t]), self.p)[0]
        return self._h_map[key](x, u, p_t)

    def _check_feedthrough(self, controller, x0) -> None:
        names = [n for n in controller.measurements if n not in self.model.state_names]
        if not names:
            return
        idx = self.model.output_index(names)
        D = np.asarray(self.model.jacobians(x0, self.u_hold, self.p)[3])[idx]
        bad = [n for n, row in zip(names, D) if np.any(np.abs(row) > 0)]
        if bad:
            raise ModelError(f"controller measurements {bad} feed through the input "
                             "directly (D != 0): the closed loop would be algebraic; "
                             "measure states or outputs without feedthrough")

    def _run_sampled(self, t_start, t_end, x0, dt_out, controller, progress=None):
        Ts = float(controller.sample_time)
        if Ts <= 0:
            raise ParameterError(f"controller sample_time must be > 0 (got {Ts})")
        t_k = self._grid(t_start, t_end, Ts)
        xs, us = [x0], []
        x = x0
        bps = self.dae.breakpoints()
        stepper = None
        if self.method in FIXED_METHODS:
            from plant.fixed_step import BatchedStep

            stepper = BatchedStep(self.model, Ts, self.h, method=self.method,
                                  rtol=self.rtol, atol=self.atol)
        every = max(1, (t_k.size - 1) // 100)
        for k in range(t_k.size - 1):
            if progress is not None and k % every == 0:
                report(progress, t_k[k] - t_start, t_end - t_start, f"t = {t_k[k]:.3g} s")
            u_nom = self.dae.u_at(np.array([t_k[k]]), self.u_hold)[0]
            y_meas = self._measure(controller, t_k[k], x, u_nom)
            u = np.atleast_1d(np.asarray(controller(float(t_k[k]), y_meas), dtype=float))
            if u.size != self.model.n_inputs or not np.all(np.isfinite(u)):
                raise ModelError(f"controller returned {u.tolist()}; expected "
                                 f"{self.model.n_inputs} finite input(s) "
                                 f"({', '.join(self.model.input_names)})")
            us.append(u)
            a, b = t_k[k], t_k[k + 1]
            if stepper is not None:
                x = self._fixed_sample(stepper, x, u, a, b)
            else:
                inner = [c for c in bps if a < c < b]
                for c0, c1 in zip([a, *inner], [*inner, b]):
                    x = self.advance(x, c0, c1 - c0, u)
            xs.append(x)
        us.append(us[-1] if us else self.u_hold)
        t, X, U = t_k, np.vstack(xs), np.vstack(us)
        step = max(1, round(dt_out / Ts))
        sel = np.r_[np.arange(0, t.size, step)]
        if sel[-1] != t.size - 1:
            sel = np.r_[sel, t.size - 1]
        return t[sel], X[sel], U[sel]

    def _fixed_sample(self, stepper, x: np.ndarray, u: np.ndarray, a: float, b: float
                      ) -> np.ndarray:
        """One controller sample [a, b] by the fixed-step scheme: the input held, the
        scheduled parameters at the substep ends (so a speed ramp enters exactly)."""
        n = max(1, int(np.ceil((b - a) / self.h - 1e-9)))
        tt = np.linspace(a, b, n + 1)
        P = self.dae.p_at(tt, self.p)
        U = np.ascontiguousarray(np.atleast_2d(u), dtype=float)
        segs = [(U, U, P[i:i + 1], P[i + 1:i + 2]) for i in range(n)]
        xn = stepper.advance(np.atleast_2d(x), segs, (b - a) / n)[0]
        if not np.all(np.isfinite(xn)):
            raise SimulationError(f"{self.method} produced non-finite states", b,
                                  dict(zip(self.model.state_names, np.ravel(x).tolist())))
        return xn

    def _run_scipy(self, t_start, t_end, x0, dt_out, controller):
        from scipy.integrate import solve_ivp

        method = self.method if self.method in SCIPY_METHODS else "LSODA"
        fj = self.model.f_and_dfdx
        f = self.model.f
        dae = self.dae

        def inputs(t, x):
            u = dae.u_at(np.array([t]), self.u_hold)[0]
            if controller is not None:
                u = np.atleast_1d(controller(t, self._measure(controller, t, x, u)))
            return u

        def p_of(t):
            return dae.p_at(np.array([t]), self.p)[0] if dae.param_schedules else self.p

        budget = {"evals": 0, "t": t_start, "x": x0}

        def rhs(t, x):
            budget["evals"] += 1
            if budget["evals"] > self.max_rhs_evals:
                raise _BudgetExceeded()
            budget["t"], budget["x"] = t, x
            return np.asarray(f(x, inputs(t, x), p_of(t))).ravel()

        def jac(t, x):
            return np.asarray(fj(x, inputs(t, x), p_of(t))[1])

        t_out = self._grid(t_start, t_end, dt_out)
        edges = [t_start, *[b for b in dae.breakpoints() if t_start < b < t_end], t_end]
        ts, xs = [np.array([t_start])], [x0[None, :]]
        x = x0
        for a, b in itertools.pairwise(edges):
            te = t_out[(t_out > a + 1e-12) & (t_out <= b + 1e-12)]
            te = np.r_[te, b] if te.size == 0 or abs(te[-1] - b) > 1e-12 else te
            try:
                sol = solve_ivp(rhs, (a, b), x, method=method, jac=jac, t_eval=te,
                                rtol=self.rtol, atol=self.atol)
            except _BudgetExceeded:
                raise SimulationError(
                    f"scipy {method} used up its budget of {self.max_rhs_evals} right-hand "
                    "side evaluations (the system is too stiff or diverges for these "
                    "tolerances)", float(budget["t"]),
                    dict(zip(self.model.state_names, np.asarray(budget["x"]).tolist()))
                ) from None
            if not sol.success:
                raise SimulationError(f"scipy {method} failed ({sol.message})",
                                      float(sol.t[-1]), dict(zip(
                                          self.model.state_names, sol.y[:, -1].tolist())))
            x = sol.y[:, -1]
            ts.append(sol.t)
            xs.append(sol.y.T)
        t = np.concatenate(ts)
        X = np.vstack(xs)
        keep = np.r_[True, np.diff(t) > 1e-12]
        t, X = t[keep], X[keep]
        U = np.vstack([inputs(tk, xk) for tk, xk in zip(t, X)])
        keep = np.isin(np.round(t, 12), np.round(np.r_[t_out, edges], 12))
        return t[keep], X[keep], U[keep]

    def _apply_events(self, res: SimResult, events: Sequence[Event], controller) -> SimResult:
        names = res.output_names
        found: list[tuple[str, float, int]] = []
        for ev in events:
            g = np.array([ev.fn(tk, xk, dict(zip(names, yk)))
                          for tk, xk, yk in zip(res.t, res.x, res.y)])
            s = np.sign(g)
            for k in range(1, g.size):
                if s[k - 1] == s[k] or (s[k - 1] == 0 and k > 1):
                    continue
                rising = g[k] > g[k - 1]
                if ev.direction and (ev.direction > 0) != rising:
                    continue
                t_ev = self._refine(ev, res, k)
                found.append((ev.name, t_ev, k))
                if ev.terminal:
                    break
        found.sort(key=lambda e: e[1])
        res.events = [(n, t) for n, t, _ in found]
        term = [f for f in found if any(e.terminal and e.name == f[0] for e in events)]
        if term:
            _name, t_ev, k = term[0]
            x_ev = self.advance(res.x[k - 1], res.t[k - 1], t_ev - res.t[k - 1],
                                res.u[k - 1]) if t_ev > res.t[k - 1] else res.x[k - 1]
            t = np.r_[res.t[:k], t_ev]
            x = np.vstack([res.x[:k], x_ev])
            u = np.vstack([res.u[:k], res.u[k - 1]])
            y = self.outputs(t, x, u)
            out = self._result(t, x, u, y)
            out.events = [(n, tt) for n, tt, _ in found if tt <= t_ev]
            out.info = res.info
            return out
        return res

    def _refine(self, ev: Event, res: SimResult, k: int) -> float:
        """Bisection for the crossing between samples k-1 and k (to 1e-9 s)."""
        a, b = res.t[k - 1], res.t[k]
        x_a, u_a = res.x[k - 1], res.u[k - 1]
        names = res.output_names

        def g(t):
            x = self.advance(x_a, a, t - a, u_a) if t > a else x_a
            y = self.outputs(np.array([t]), x[None, :], u_a[None, :])[0]
            return ev.fn(t, x, dict(zip(names, y)))

        ga = g(a)
        lo, hi = a, b
        while hi - lo > 1e-9:
            mid = 0.5 * (lo + hi)
            gm = g(mid)
            if np.sign(gm) == np.sign(ga):
                lo, ga = mid, gm
            else:
                hi = mid
        return 0.5 * (lo + hi)


class _BudgetExceeded(Exception):
    """Raised inside scipy's right-hand side when the evaluation budget is used up."""


def _casadi_reason(exc: Exception) -> str:
    """The CVODES/IDAS return flag or last line of a casadi error, without the C++ trace."""
    text = str(exc)
    for flag in ("CV_TOO_MUCH_WORK", "CV_CONV_FAILURE", "CV_ERR_FAILURE", "CV_RHSFUNC_FAIL",
                 "CV_TOO_CLOSE", "CV_LSETUP_FAIL", "CV_LSOLVE_FAIL", "IDA_TOO_MUCH_WORK",
                 "IDA_CONV_FAIL", "IDA_ERR_FAIL", "IDA_RES_FAIL"):
        if flag in text:
            return flag
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1][:160] if lines else type(exc).__name__


def simulate(model: SymbolicModel, params: BrakeParams, t_end: float, *,
             inputs: Mapping[str, float | Schedule] | None = None,
             param_schedules: Mapping[str, Schedule] | None = None,
             x0=None, dt_out: float = 5e-4, controller: Controller | None = None,
             events: Sequence[Event] = (), rtol: float = 1e-8, atol: float = 1e-10,
             method: str = "auto", h: float = 1e-4) -> SimResult:
    """Simulate ``model`` once; see :class:`Simulator` for the arguments.

    Examples
    --------
    The thesis run of Fig. 4.5 (rest, voltage step to 100 V at 0.3 s)::

        from plant.schedules import step
        res = simulate(model, params, 10.0, inputs={"u_src": step(0.3, 0.0, 100.0)})
    """
    sim = Simulator(model, params, inputs=inputs, param_schedules=param_schedules,
                    rtol=rtol, atol=atol, method=method, h=h)
    return sim.run(t_end, x0, dt_out=dt_out, controller=controller, events=events)
