"""Behaviour cloning (DAgger) of a model-based damping controller into a policy network.

A policy trained from scratch under the braking-force contract learns little in the few
tens of thousands of env steps a shared machine affords (PPO, 40 960 steps: no damping on
the lever, double or single model, docs/envs.md). The washout LQR of the evaluation
harness does damp the same envs. So the policy network is first fitted to it
(sample-efficient, supervised), then fine-tuned with RL (:func:`controllers.rl.train.train`,
``init_policy``):

- :class:`LinearExpert`: the washout state feedback (controllers/washout.py around
  controllers/lqr.py) designed on the env's own actuated model at a design point,
  acting on the env's *true* state and returning normalised env actions, for N plants at
  once;
- :func:`dagger`: DAgger (Ross et al., 2011): roll out a mixture of expert and the
  current student on the batched env (:class:`envs.vector.BatchedTrackBrake`), label
  every visited observation with the expert's action, aggregate, refit;
- :func:`fit_mlp`: the student, an MLP of the SB3 PPO actor's shape (tanh hidden layers,
  linear output clipped to [-1, 1]) on the env's *sensor* observations (noise included):
  the student never sees the state;
- :func:`bc_policy`: the student as an :class:`controllers.rl.export.ExportedPolicy`
  (pickle-free, runs in the harness and the C header like every policy);
- :class:`ScheduledExpert`: a *privileged* teacher for the flexible frame: the washout
  LQR designed at each plant's own e_z and friction level and scheduled over the speed
  (what a fixed-gain design cannot know), interpolated on a design grid;
- :class:`ObsHighpass`: the student's observation features, the env's normalised
  sensors behind the same washout (high-pass) the teacher uses, stacked over the last
  periods (the :class:`controllers.rl.policy.PolicyController` of a policy whose
  metadata names ``obs_highpass_tau`` computes exactly these features).

References
----------
S. Ross, G. Gordon, D. Bagnell, "A reduction of imitation learning and structured
prediction to no-regret online learning", AISTATS 2011.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from controllers.rl.export import ExportedPolicy
from controllers.scheduling import grid_weights
from envs.config import PlantSetup
from envs.vector import BatchedTrackBrake
from plant.errors import ParameterError

__all__ = ["DaggerResult", "LinearExpert", "ObsHighpass", "ScheduledExpert", "bc_policy",
           "dagger", "fit_mlp"]


class _WashoutState:
    """The experts' washout low-pass ``z(k+1) = e z(k) + (1 - e) x(k)``, a row per plant."""

    e: float
    _z: np.ndarray | None

    def reset(self, X: np.ndarray, rows: Sequence[int] | np.ndarray | None = None) -> None:
        """Start the washout at the states ``X`` ((N, n_x); only ``rows`` if given)."""
        X = np.atleast_2d(X)
        if rows is None or self._z is None:
            self._z = X.copy()
        else:
            self._z[list(rows)] = X[list(rows)]

    def _washed(self, X: np.ndarray) -> np.ndarray:
        """The washed-out states ``x - z`` (N, n_x), then one step of the low-pass
        (z starts at the first state)."""
        z = self._z if self._z is not None else X.copy()
        self._z = self.e * z + (1.0 - self.e) * X
        return X - z


class LinearExpert(_WashoutState):
    """Washout state feedback as an expert of normalised env actions for N plants.

    ``a = clip(-(K (x - z)) / span, -1, 1)`` with the washout low-pass
    ``z(k+1) = e z(k) + (1 - e) x(k)``, ``e = exp(-dt / tau)``, z starting at the first
    state (exactly :class:`controllers.washout.Washout` around
    :class:`controllers.lqr.StateFeedback`, whose operating point cancels); with
    ``tau=None`` the plain state feedback ``a = (u_op - nominal - K (x - x_op)) / span``.

    Parameters
    ----------
    setup : PlantSetup
        The env's setup (model, command channels, spans).
    K : array (n_a, n_x)
        Gains from the state deviation to the commanded inputs, in the order of
        ``setup.cmd_names`` (SI).
    x_op, u_op : array
        Design operating point: state (n_x) and commanded inputs (n_a).
    tau : float or None
        Washout time constant (s).
    """

    def __init__(self, setup: PlantSetup, K, x_op, u_op, tau: float | None = 0.05) -> None:
        self.setup = setup
        self.K = np.asarray(K, float)
        n_a, n_x = setup.n_act, setup.model.n_states
        if self.K.shape != (n_a, n_x):
            raise ParameterError(f"K has shape {self.K.shape}; expected ({n_a}, {n_x})")
        self.x_op = np.asarray(x_op, float)
        self.u_op = np.asarray(u_op, float)
        self.tau = tau
        dt = setup.config.dt
        self.e = 0.0 if tau is None else float(np.exp(-dt / tau))
        self._inv_span = 1.0 / setup.cmd_span_v
        self._z: np.ndarray | None = None
        self.design_info: dict[str, Any] = {}

    @classmethod
    def design(cls, setup: PlantSetup, inputs: str = "voltage", v_kmh: float = 20.0,
               mu_level: str | None = "mean", tau: float | None = 0.05,
               **lqr_kw: Any) -> LinearExpert:
        """Discrete LQR (Bryson weights, :func:`controllers.lqr.design_lqr`) on the env's
        actuated model at ``v_kmh`` and the friction level ``mu_level``, sampled at the
        env's control period."""
        from controllers.linear_plant import linear_plant
        from controllers.lqr import design_lqr
        from plant.units import kmh_to_ms

        p = setup.params.replace(v=kmh_to_ms(v_kmh))
        if mu_level is not None and p.friction_law == "fit":
            p = p.replace(mu_level=mu_level)
        lp = linear_plant(setup.model, p)
        c = design_lqr(lp, inputs, sample_time=setup.config.dt, **lqr_kw)
        names = [c.input_names[i] for i in c.controlled]
        missing = [n for n in setup.cmd_names if n not in names]
        if missing or list(c.measurements) != list(setup.model.state_names):
            raise ParameterError(f"the LQR on inputs {inputs!r} controls {names}; the env "
                                 f"commands {list(setup.cmd_names)}")
        rows = [names.index(n) for n in setup.cmd_names]
        u_op = np.array([c.u_op[c.controlled[r]] for r in rows])
        ex = cls(setup, c.K[rows], c.x_op, u_op, tau)
        ex.design_info = {"inputs": inputs, "v_kmh": v_kmh, "mu_level": mu_level,
                          "tau": tau, "sample_time": setup.config.dt, **lqr_kw}
        return ex

    def start(self, rows: Sequence[int] | np.ndarray, draws: Sequence[dict]) -> None:
        """New episodes of ``rows`` with the episode draws ``draws`` (fixed gains: unused)."""

    def act(self, X: np.ndarray, v: np.ndarray | None = None) -> np.ndarray:
        """Normalised actions (N, n_a) for the states ``X`` (N, n_x); advances the washout.
        ``v`` (the plants' speeds) is ignored: the gains are fixed."""
        X = np.atleast_2d(X)
        if self.tau is None:
            du = (self.u_op - self.setup.cmd_nom_v) - (X - self.x_op) @ self.K.T
        else:
            du = -self._washed(X) @ self.K.T
        return np.clip(du * self._inv_span, -1.0, 1.0)


class ScheduledExpert(_WashoutState):
    """Privileged washout LQR: gains designed at each plant's own e_z and friction level,
    scheduled over the speed.

    For every friction level in ``gains`` a table ``K[e, j]`` of discrete LQR gains
    (Bryson weights, :func:`controllers.scheduling.design_scheduled` along mu(v) with the
    frame's steady state continued in speed) over the pick-up welding offsets
    ``ez_grid`` (m) and the speeds ``v_grid`` (m/s). A plant's gains are interpolated
    linearly in e_z when its episode starts (:meth:`start`, from the episode draws) and
    in its speed at every period; the action is the washout state feedback of
    :class:`LinearExpert`, ``a = clip(-K(v) (x - z) / span, -1, 1)``. The teacher knows
    e_z, mu level and speed (privileged information); the student sees sensors only.

    Parameters
    ----------
    setup : PlantSetup
        The env's setup.
    ez_grid : array (n_e,)
        Increasing e_z values of the design grid (m).
    v_grid : array (n_v,)
        Increasing design speeds (m/s).
    gains : dict of str to array (n_e, n_v, n_a, n_x)
        Gains per friction level, rows in the order of ``setup.cmd_names`` (SI).
    tau : float
        Washout time constant (s).
    """

    def __init__(self, setup: PlantSetup, ez_grid, v_grid, gains: dict[str, np.ndarray],
                 tau: float = 0.05) -> None:
        self.setup = setup
        self.ez_grid = np.asarray(ez_grid, float)
        self.v_grid = np.asarray(v_grid, float)
        n_a, n_x = setup.n_act, setup.model.n_states
        shape = (self.ez_grid.size, self.v_grid.size, n_a, n_x)
        self.gains = {k: np.asarray(K, float) for k, K in gains.items()}
        for k, K in self.gains.items():
            if K.shape != shape:
                raise ParameterError(f"gains[{k!r}] has shape {K.shape}; expected {shape}")
        for name, g in (("ez_grid", self.ez_grid), ("v_grid", self.v_grid)):
            if g.ndim != 1 or g.size < 1 or np.any(np.diff(g) <= 0):
                raise ParameterError(f"{name} {g.tolist()} must be increasing")
        self.tau = float(tau)
        self.e = float(np.exp(-setup.config.dt / tau))
        self._inv_span = 1.0 / setup.cmd_span_v
        self._K: np.ndarray | None = None  # (N, n_v, n_a, n_x) per plant
        self._z: np.ndarray | None = None
        self.design_info: dict[str, Any] = {}

    @classmethod
    def design(cls, setup: PlantSetup, ez_grid_mm: Sequence[float] = (0.0, 0.25, 0.5, 0.75, 1.0),
               mu_levels: Sequence[str] = ("low", "mean", "high"),
               v_grid_kmh: Sequence[float] = (3, 6, 10, 15, 20, 27, 35, 44),
               tau: float = 0.05, rel: float = 10.0,
               progress: Callable[[int, int, str], None] | None = None) -> ScheduledExpert:
        """Design the gain tables on the env's actuated model (one scheduled LQR per
        (e_z, mu level), sampled at the env's control period)."""
        from controllers.scheduling import design_scheduled
        from plant.units import kmh_to_ms

        names = list(setup.model.input_names)
        rows = [names.index(n) for n in setup.cmd_names]
        gains: dict[str, np.ndarray] = {}
        total, done = len(ez_grid_mm) * len(mu_levels), 0
        for lvl in mu_levels:
            tab = []
            for ez in ez_grid_mm:
                p = setup.params.replace(e_z=float(ez) * 1e-3, mu_level=lvl)
                sc = design_scheduled(setup.model, p, v_grid_kmh, "pressure", mu_level=lvl,
                                      sample_time=setup.config.dt, rel=rel)
                ctl = list(sc.controlled)
                if sorted(ctl) != sorted(rows):
                    raise ParameterError(f"the scheduled LQR controls {[names[i] for i in ctl]}"
                                         f"; the env commands {list(setup.cmd_names)}")
                tab.append(sc.K[:, [ctl.index(r) for r in rows], :])
                done += 1
                if progress is not None:
                    progress(done, total, f"teacher {lvl} mu, e_z {ez:g} mm")
            gains[lvl] = np.array(tab)
        ex = cls(setup, np.asarray(ez_grid_mm, float) * 1e-3, kmh_to_ms(np.asarray(
            v_grid_kmh, float)), gains, tau)
        ex.design_info = {"controller": "washout LQR scheduled over v at the plant's own "
                          "e_z and mu level (privileged)", "ez_grid_mm": list(ez_grid_mm),
                          "mu_levels": list(mu_levels), "v_grid_kmh": list(v_grid_kmh),
                          "tau": tau, "rel": rel, "sample_time": setup.config.dt}
        return ex

    def gains_for(self, e_z: float, mu_level: str) -> np.ndarray:
        """Gain table over the speed grid (n_v, n_a, n_x) at ``e_z`` (m), linear in e_z
        between the grid values (held beyond them)."""
        if mu_level not in self.gains:
            raise ParameterError(f"no teacher gains for mu level {mu_level!r}; designed for "
                                 f"{sorted(self.gains)}")
        K = self.gains[mu_level]
        j0, j1, w = grid_weights(self.ez_grid, e_z)
        return (1 - w) * K[j0] + w * K[j1]

    def start(self, rows: Sequence[int] | np.ndarray, draws: Sequence[dict]) -> None:
        """Gains of the new episodes of ``rows`` from their draws (``e_z`` in m,
        ``mu_level``; missing ones: the setup's own values)."""
        p = self.setup.params
        for i, d in zip(rows, draws, strict=True):
            K = self.gains_for(float(d.get("e_z", p.e_z)), str(d.get("mu_level", p.mu_level)))
            if self._K is None or int(i) >= len(self._K):
                new = np.zeros((int(i) + 1, *K.shape))
                if self._K is not None:
                    new[:len(self._K)] = self._K
                self._K = new
            self._K[int(i)] = K

    def act(self, X: np.ndarray, v: np.ndarray | None = None) -> np.ndarray:
        """Normalised actions (N, n_a) for the states ``X`` at the speeds ``v`` (m/s)."""
        X = np.atleast_2d(X)
        if self._K is None or len(self._K) < len(X):
            raise ParameterError("ScheduledExpert.start must name every plant's episode "
                                 "before act")
        if v is None:
            raise ParameterError("ScheduledExpert.act needs the plants' speeds v")
        j, j1, w = grid_weights(self.v_grid, v)
        rows = np.arange(len(X))
        K = (1 - w)[:, None, None] * self._K[rows, j] + w[:, None, None] * self._K[rows, j1]
        du = -np.einsum("nax,nx->na", K, self._washed(X))
        return np.clip(du * self._inv_span, -1.0, 1.0)


class ObsHighpass:
    """Student features: the env's normalised observations high-passed and stacked.

    Per plant ``h = clip(o - z, +-clip)``, ``z(k+1) = a z(k) + (1 - a) o(k)``,
    ``a = exp(-dt / tau)``, z starting at the episode's first observation (so h = 0
    there, bumpless, like :class:`controllers.washout.Washout`); the feature vector is the
    last ``stack`` values of h, oldest first (filled with the first at a reset, like the
    env's ``obs_stack``). A static offset of the measurements (speed, e_z, mu move the
    steady state) does not reach the policy, exactly as for the washout teacher.

    Parameters
    ----------
    n_rows, n_obs : int
        Plants and normalised signals per plant.
    dt, tau : float
        Sample period and washout time constant (s).
    stack : int
        History length (periods).
    clip : float
        Bound of the high-passed values (normalised units).
    """

    def __init__(self, n_rows: int, n_obs: int, dt: float, tau: float = 0.05, stack: int = 1,
                 clip: float = 10.0) -> None:
        if not tau > 0 or int(stack) < 1:
            raise ParameterError(f"ObsHighpass needs tau > 0 (got {tau!r}) and stack >= 1 "
                                 f"(got {stack!r})")
        self.a = float(np.exp(-dt / tau))
        self.tau, self.stack, self.clip = float(tau), int(stack), float(clip)
        self.z = np.zeros((n_rows, n_obs))
        self.hist = np.zeros((n_rows, self.stack, n_obs))

    @property
    def n_features(self) -> int:
        """Length of a feature vector."""
        return self.hist.shape[1] * self.hist.shape[2]

    def reset(self, obs: np.ndarray, rows: Sequence[int] | np.ndarray | None = None
              ) -> np.ndarray:
        """Start ``rows`` (default: all) at their observations ``obs`` (all rows' array);
        returns every row's features."""
        idx = np.arange(len(self.z)) if rows is None else np.asarray(list(rows), int)
        obs = np.asarray(obs, float)
        self.z[idx] = obs[idx]
        self.hist[idx] = 0.0
        return self.features()

    def step(self, obs: np.ndarray) -> np.ndarray:
        """Features after the new observations ``obs`` (N, n_obs); advances the filter."""
        obs = np.asarray(obs, float)
        h = np.clip(obs - self.z, -self.clip, self.clip)
        self.z = self.a * self.z + (1.0 - self.a) * obs
        self.hist[:, :-1] = self.hist[:, 1:]
        self.hist[:, -1] = h
        return self.features()

    def features(self) -> np.ndarray:
        """Current feature vectors (N, stack * n_obs), float32 like the env's obs."""
        return self.hist.reshape(len(self.hist), -1).astype(np.float32)


@dataclass
class DaggerResult:
    """What :func:`dagger` produced.

    Attributes
    ----------
    layers : list of (W, b)
        The final student.
    obs, act : numpy.ndarray
        The aggregated data set (observations, expert actions).
    history : list of dict
        Per iteration: ``beta``, samples, fit loss, mean return of the rollouts and the
        share of the expert's actions at the ±1 limit.
    """

    layers: list[tuple[np.ndarray, np.ndarray]]
    obs: np.ndarray
    act: np.ndarray
    history: list[dict] = field(default_factory=list)


def fit_mlp(obs: np.ndarray, act: np.ndarray, hidden: Sequence[int] = (64, 64),
            epochs: int = 30, lr: float = 1e-3, batch: int = 1024, seed: int = 0,
            init: list[tuple[np.ndarray, np.ndarray]] | None = None
            ) -> tuple[list[tuple[np.ndarray, np.ndarray]], float]:
    """Least-squares fit of a tanh MLP (linear output) to ``act`` (Adam, minibatches).

    Returns the layers ``[(W, b), ...]`` (W of shape (out, in)) and the final mean
    squared error on the whole set.
    """
    import torch

    if len(obs) != len(act) or len(obs) == 0:
        raise ParameterError(f"fit_mlp needs as many observations ({len(obs)}) as actions "
                             f"({len(act)}), at least one")
    torch.set_num_threads(1)  # small MLP: one thread is fastest on a shared machine
    g = torch.Generator().manual_seed(int(seed))
    torch.manual_seed(int(seed))
    sizes = [obs.shape[1], *hidden, act.shape[1]]
    mods: list[torch.nn.Module] = []
    for k in range(len(sizes) - 1):
        mods.append(torch.nn.Linear(sizes[k], sizes[k + 1]))
        if k < len(sizes) - 2:
            mods.append(torch.nn.Tanh())
    net = torch.nn.Sequential(*mods)
    lin = [m for m in mods if isinstance(m, torch.nn.Linear)]
    if init is not None:
        with torch.no_grad():
            for m, (W, b) in zip(lin, init, strict=True):
                m.weight.copy_(torch.as_tensor(W, dtype=torch.float32))
                m.bias.copy_(torch.as_tensor(b, dtype=torch.float32))
    X = torch.as_tensor(np.asarray(obs, np.float32))
    Y = torch.as_tensor(np.asarray(act, np.float32))
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    n = len(X)
    for _ in range(int(epochs)):
        perm = torch.randperm(n, generator=g)
        for i in range(0, n, batch):
            idx = perm[i:i + batch]
            opt.zero_grad()
            loss = torch.mean((net(X[idx]) - Y[idx]) ** 2)
            loss.backward()
            opt.step()
    with torch.no_grad():
        mse = float(torch.mean((net(X) - Y) ** 2))
    return [(m.weight.detach().numpy().astype(float), m.bias.detach().numpy().astype(float))
            for m in lin], mse


def _forward(layers, obs: np.ndarray) -> np.ndarray:
    h = obs
    for k, (W, b) in enumerate(layers):
        h = h @ W.T + b
        if k < len(layers) - 1:
            h = np.tanh(h)
    return np.clip(h, -1.0, 1.0)


def dagger(batch: BatchedTrackBrake, expert: LinearExpert | ScheduledExpert,
           iterations: int = 6, periods: int = 500, betas: Sequence[float] | None = None,
           hidden: Sequence[int] = (64, 64), epochs: int = 8, seed: int = 0,
           progress: Callable[[int, int, str], None] | None = None,
           features: ObsHighpass | None = None) -> DaggerResult:
    """DAgger on the batched env: roll out, label with the expert, aggregate, refit.

    Iteration ``j`` rolls out ``periods`` control periods of every plant of ``batch``
    (finished plants are reset; so are the expert's washout rows), each episode acted by
    the expert with probability ``betas[j]`` (default 1, 0.5, 0.25, 0, ...) and by the
    current student otherwise, and records (student input, expert action) at every
    period. The expert sees the true state and the plants' speeds, and is told each
    episode's draws (:meth:`ScheduledExpert.start`).

    Parameters
    ----------
    batch : BatchedTrackBrake
        The training plants (seeded by the caller).
    expert : LinearExpert or ScheduledExpert
        The teacher.
    iterations, periods : int
        DAgger iterations and control periods per plant per iteration.
    betas : sequence of float, optional
        Expert share per iteration.
    hidden, epochs, seed
        Student network and fit (:func:`fit_mlp`; warm-started from the previous fit).
    progress : callable, optional
        ``progress(done, total, label)``.
    features : ObsHighpass, optional
        The student's input computed from the env's observations (default: the
        observations themselves).
    """
    n = batch.num_envs
    rng = np.random.default_rng(seed)
    if betas is None:
        betas = [1.0, 0.5, 0.25] + [0.0] * max(0, iterations - 3)
    betas = list(betas)[:iterations]
    obs_all: list[np.ndarray] = []
    act_all: list[np.ndarray] = []
    layers: list[tuple[np.ndarray, np.ndarray]] | None = None
    history: list[dict] = []
    iv = batch.setup.v_index
    obs, _ = batch.reset_all()
    feat = obs if features is None else features.reset(obs)
    expert.start(range(n), batch.draws)
    expert.reset(batch.X)
    for j, beta in enumerate(betas):
        use = rng.random(n) < beta
        O = np.empty((periods, n, feat.shape[1]))
        Aexp = np.empty((periods, n, batch.setup.n_act))
        ret = np.zeros(n)
        rets: list[float] = []
        for k in range(periods):
            a_exp = expert.act(batch.X, batch.P[:, iv])
            O[k], Aexp[k] = feat, a_exp
            a = a_exp if layers is None else np.where(use[:, None], a_exp,
                                                      _forward(layers, feat))
            obs, r, term, trunc, _ = batch.step(a)
            ret += r
            done = np.flatnonzero(term | trunc)
            for i in done:
                rets.append(float(ret[i]))
                ret[i] = 0.0
                obs[i], _ = batch.reset_one(int(i))
                use[i] = rng.random() < beta
            if features is None:
                feat = obs
            else:
                feat = features.step(obs)
                if done.size:
                    feat = features.reset(obs, done)
            if done.size:
                expert.start(done, [batch.draws[int(i)] for i in done])
                expert.reset(batch.X, done)
        obs_all.append(O.reshape(-1, O.shape[-1]))
        act_all.append(Aexp.reshape(-1, Aexp.shape[-1]))
        X, Y = np.concatenate(obs_all), np.concatenate(act_all)
        layers, mse = fit_mlp(X, Y, hidden, epochs, seed=seed + j, init=layers)
        history.append({"iteration": j, "beta": float(beta), "samples": len(X),
                        "mse": mse, "episodes": len(rets),
                        "mean_return": float(np.mean(rets)) if rets else float("nan"),
                        "expert_saturated": float(np.mean(np.abs(Y) >= 1.0))})
        if progress is not None:
            progress(j + 1, len(betas), f"DAgger mse {mse:.2e}")
    assert layers is not None
    return DaggerResult(layers, np.concatenate(obs_all), np.concatenate(act_all), history)


def bc_policy(layers: list[tuple[np.ndarray, np.ndarray]], meta: dict) -> ExportedPolicy:
    """The student as an exported policy (tanh hidden layers, clipped linear output)."""
    Ws = [np.asarray(W, float) for W, _ in layers]
    bs = [np.asarray(b, float) for _, b in layers]
    acts = ["tanh"] * (len(layers) - 1) + ["identity"]
    n_a = Ws[-1].shape[0]
    return ExportedPolicy(Ws, bs, acts, "clip", -np.ones(n_a), np.ones(n_a), meta=dict(meta))
