"""Batched track-brake environments: N plants stepped in one compiled call.

:class:`BatchedTrackBrake` holds N plants of one configuration and advances all of
them with the ``Function.map(N)`` of the compiled step (:mod:`envs.compiled`); the
reward, observation and episode logic is the same as :class:`envs.track_brake.TrackBrakeEnv`
(shared functions of :mod:`envs.reward` and :mod:`envs.episode`), so plant ``i`` seeded
with ``seed + i`` reproduces a single env seeded with ``seed + i`` exactly. Finished
plants are reset in the same step (auto-reset).

Two faces:

- :class:`TrackBrakeVectorEnv`, a ``gymnasium.vector.VectorEnv`` (``autoreset_mode``
  SAME_STEP: ``info["final_obs"]``/``info["final_info"]`` carry the last observation and
  info of finished plants); also built by ``gymnasium.make_vec(id, num_envs,
  vectorization_mode="vector_entry_point")``;
- :class:`TrackBrakeSB3VecEnv`, a stable-baselines3 ``VecEnv`` (``terminal_observation``
  and ``TimeLimit.truncated`` in the per-plant info dicts).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs.config import EnvConfig, plant_setup
from envs.driver import NOISE_BLOCK, REC_HEAD, PeriodDriver
from envs.episode import sample_episode
from envs.errors import ActionError
from envs.reward import contract_summary
from envs.track_brake import add_noise, measure_at

__all__ = ["BatchedTrackBrake", "TrackBrakeSB3VecEnv", "TrackBrakeVectorEnv"]

INFO_KEYS = ("t", "F_B", "F_B_mean", "F_B_ref", "cmd", "cmd_applied", "saturated",
             "r_vib", "r_def", "r_cmd", "r_u", "r_term")
"""Per-step info entries (arrays over the plants; ``cmd``, ``cmd_applied`` (N, n_a))."""

_I_CMD = len(REC_HEAD)


class BatchedTrackBrake:
    """N track-brake plants of one configuration, stepped together.

    Parameters
    ----------
    num_envs : int
        Number of plants N.
    **kwargs
        Arguments of :class:`envs.track_brake.TrackBrakeEnv`.
    """

    def __init__(self, num_envs: int, **kwargs: Any) -> None:
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r} must be an integer >= 1")
        n = int(num_envs)
        self.num_envs = n
        self.render_mode = None
        self.config = EnvConfig.from_kwargs(kwargs)
        s = self.setup = plant_setup(self.config)
        cfg = self.config
        lay = s.layout
        self._n_a = lay.n_a
        self.single_action_space, self.single_observation_space = s.spaces()
        self._nm = lay.n_m
        self._braking = cfg.scenario == "braking"
        self._hold = cfg.hold_steps
        self._noise = s.obs_noise_std if np.any(s.obs_noise_std > 0) else None
        self._kernel_noise = self._noise is not None and self._hold == 1
        n_max = cfg.n_steps
        # the plants' buffers and the one call of a control period (envs/driver.py)
        d = self._drv = PeriodDriver(s, n, self._kernel_noise, self._braking,
                                     self._braking and not s.frame,
                                     n_max if self._braking else 1)
        self.X, self.A, self.P, self.Z, self.K = d.X, d.A, d.P, d.Z, d.K
        self.INFO, self.nblock, self.npos = d.INFO, d.NB, d.POS
        self.k, self.n_steps = d.KSTEP, d.NSTEPS
        self.V_TAB: Any = d.VT if self._braking else None
        self.F_REF = d.FR
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(n)]
        self.delay = np.zeros((n, cfg.obs_delay + 1, s.n_meas), np.float32)
        self.stack = np.zeros((n, int(cfg.obs_stack), s.n_meas), np.float32)
        self.held = np.zeros((n, s.n_meas), np.float32)
        self.n_done = 0
        self._rows = np.arange(n)
        self.draws: list[dict] = [{} for _ in range(n)]
        self._stepper = s.make_stepper()

    # --- episodes -----------------------------------------------------------------------
    def seed(self, seeds) -> None:
        """Re-seed plant i's RNG with ``seeds[i]`` (None: fresh entropy)."""
        for i, sd in enumerate(seeds):
            self.rngs[i] = seeding.np_random(sd)[0]
            self.npos[i] = NOISE_BLOCK

    def reset_one(self, i: int) -> tuple[np.ndarray, dict]:
        """Start a new episode of plant ``i``; returns its observation and info."""
        obs, infos = self.reset_rows([i])
        return obs[0], infos[0]

    def reset_rows(self, rows) -> tuple[np.ndarray, list[dict]]:
        """Start new episodes of the plants ``rows`` (each from its own generator, as
        :meth:`reset_one` one by one); returns their observations (len(rows), n_obs)
        and infos."""
        s = self.setup
        idx = np.asarray(rows, dtype=np.int64).reshape(-1)
        eps = [sample_episode(s, self.rngs[i]) for i in idx.tolist()]
        self.X[idx] = [ep.x0 for ep in eps]
        if self._stepper is not None:
            self._stepper.reset_rows(idx.tolist())
        self.P[idx] = [ep.p for ep in eps]
        self.Z[idx] = [ep.z0 for ep in eps]
        f0 = [float(ep.F_ref[0]) for ep in eps]
        self.K[idx, 0] = f0
        self.k[idx] = 0
        self.n_steps[idx] = [ep.n_steps for ep in eps]
        if self._braking:
            for i, ep in zip(idx.tolist(), eps, strict=True):
                self.V_TAB[i] = 0.0
                self.V_TAB[i, :ep.n_steps] = ep.v_tab
                self.F_REF[i] = ep.F_ref[-1]
                self.F_REF[i, :ep.n_steps] = ep.F_ref
        obs = np.empty((len(eps), s.n_meas), np.float32)
        for j, ep in enumerate(eps):
            obs[j] = measure_at(s, ep.x0, ep.p)
        if self._noise is not None:
            obs = add_noise(obs, self._noise, self._draw(idx), self.config.obs_clip)
        self.held[idx] = obs
        self.delay[idx] = obs[:, None, :]
        self.stack[idx] = obs[:, None, :]
        infos = []
        for i, ep, f in zip(idx.tolist(), eps, f0, strict=True):
            self.draws[i] = dict(ep.draws)
            infos.append({"t": 0.0, "F_B_ref": f, "draws": dict(ep.draws)})
        if self.stack.shape[1] == 1:
            return obs, infos
        return self.stack[idx].reshape(len(eps), -1), infos

    def reset_all(self) -> tuple[np.ndarray, list[dict]]:
        """Reset every plant."""
        return self.reset_rows(range(self.num_envs))

    # --- stepping -----------------------------------------------------------------------
    def check_actions(self, actions) -> np.ndarray:
        """Validate ``actions`` (shape (N, n_a), or (N,) for one channel)."""
        a = np.asarray(actions, dtype=float)
        na = self._n_a
        if na == 1 and a.shape == (self.num_envs,):
            a = a[:, None]
        if a.shape != (self.num_envs, na):
            raise ActionError(
                f"actions have shape {a.shape}; expected ({self.num_envs}, {na}) "
                f"(normalised commands in [-1, 1] for {', '.join(self.setup.cmd_names)}, "
                "one row per plant)"
            )
        return a

    def step(self, actions):
        """Advance every plant one period (no reset); returns obs, r, term, trunc, info.

        ``n_done`` is then the number of plants whose episode ended.
        """
        if type(actions) is np.ndarray and actions.shape == self.A.shape:
            self.A[...] = actions
        else:
            self.A[...] = self.check_actions(actions)
        cfg = self.config
        d = self._drv
        if self._stepper is not None:
            if self._braking:
                kc = np.minimum(self.k, self.n_steps - 1)
                self.P[:, self.setup.v_index] = self.V_TAB[self._rows, kc]
                self.K[:, 0] = self.F_REF[self._rows, kc]
            if not np.isfinite(self.A).all():
                bad = np.flatnonzero(~np.isfinite(self.A).all(axis=1)).tolist()
                raise ActionError(f"actions of plant(s) {bad} are not finite")
            self.X[...] = self.setup.frame_advance(
                self._stepper, self.X, self.setup.command_inputs(self.A), self.P)
        rc = self._drv.drive()
        if rc < 0:
            rc = self._redrive()
        self.n_done = rc
        obs = d.OBS32.copy()  # zeros once integrity is lost
        rec = d.REC.copy()
        flags = d.FLAGS.copy().view(bool)
        terminated, truncated = flags[0], flags[1]
        if self._hold > 1:
            obs = self._sensed_all(obs, self.k)
        if cfg.obs_delay:
            self.delay[:, :-1] = self.delay[:, 1:]
            self.delay[:, -1] = obs
            obs = self.delay[:, 0].copy()
        if cfg.obs_stack > 1:
            self.stack[:, :-1] = self.stack[:, 1:]
            self.stack[:, -1] = obs
            obs = self.stack.reshape(self.num_envs, -1).copy()
        na = self._n_a
        i = _I_CMD
        if na == 1:
            cmd, applied = rec[i], rec[i + 1]
        else:
            cmd, applied = rec[i:i + na].T, rec[i + na:i + 2 * na].T
        info = {
            "t": rec[12], "F_B": rec[6], "F_B_mean": rec[7], "F_B_ref": rec[13], "cmd": cmd,
            "cmd_applied": applied, "saturated": flags[2], "r_vib": rec[8], "r_def": rec[9],
            "r_cmd": rec[10], "r_u": rec[11], "r_term": rec[1],
        }
        return obs, rec[0], terminated, truncated, info

    def _redrive(self) -> int:
        """New noise blocks for the plants that used theirs up (then drive again), or
        raise for non-finite actions."""
        rc = -2
        while rc == -2:
            exhausted = np.flatnonzero(self.npos >= NOISE_BLOCK)
            for i in exhausted:
                self.nblock[i] = self.rngs[i].standard_normal(self.nblock.shape[1:])
                self.npos[i] = 0
            rc = self._drv.drive()
        if rc == -3:
            raise ActionError(f"actions of plant(s) {self._drv.bad_rows()} are not finite")
        if rc < 0:  # pragma: no cover - the generated code does not fail
            raise RuntimeError("compiled control period failed")
        return rc

    def contract(self, i: int) -> dict:
        """Braking-force contract metrics of plant ``i``'s episode so far."""
        s = self.setup
        return contract_summary(self.Z[i], s.layout, int(self.k[i]), self.config.dt,
                                s.cmd_names)

    # --- helpers ------------------------------------------------------------------------
    def _draw(self, rows: np.ndarray) -> np.ndarray:
        """The next noise sample of each plant in ``rows`` (blocks as the single env)."""
        pos = self.npos
        for i in rows[pos[rows] >= NOISE_BLOCK]:
            self.nblock[i] = self.rngs[i].standard_normal(self.nblock.shape[1:])
            pos[i] = 0
        z = self.nblock[rows, pos[rows]]
        pos[rows] += 1
        return z

    def _sensed_all(self, obs: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Noise and sample-and-hold for every plant at its period count ``k``."""
        sample = (k % self._hold == 0) if self._hold > 1 else np.ones(len(k), bool)
        rows = np.flatnonzero(sample)
        if rows.size:
            new = obs[rows]
            if self._noise is not None:
                new = add_noise(new, self._noise, self._draw(rows), self.config.obs_clip)
            self.held[rows] = new
        return self.held.copy()


def _split_info(info: dict, i: int) -> dict:
    return {k: ((v[i].item() if v.ndim == 1 else v[i].copy()) if isinstance(v, np.ndarray)
                else v[i]) for k, v in info.items()}


def _split_rows(info: dict, idx: np.ndarray) -> list[dict]:
    """``[_split_info(info, i) for i in idx]`` with one gather per entry."""
    cols = {}
    for k, v in info.items():
        if isinstance(v, np.ndarray):
            sel = v[idx]
            cols[k] = sel.tolist() if v.ndim == 1 else list(sel)
        else:
            cols[k] = [v[i] for i in idx.tolist()]
    keys = list(cols)
    return [dict(zip(keys, vals, strict=True)) for vals in zip(*cols.values(), strict=True)]


class TrackBrakeVectorEnv(VectorEnv):
    """Gymnasium vector env over :class:`BatchedTrackBrake` (SAME_STEP auto-reset).

    Parameters
    ----------
    num_envs : int
        Number of plants.
    render_mode : None
        Rendering is not supported for the batch (render a single env instead).
    **kwargs
        Arguments of :class:`envs.track_brake.TrackBrakeEnv`.
    """

    # an instance attribute of gymnasium.vector.VectorEnv, so not a ClassVar
    metadata: dict[str, Any] = {  # noqa: RUF012
        "autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs: Any):
        if render_mode is not None:
            raise ValueError("TrackBrakeVectorEnv does not render; use a single env")
        self.batch = BatchedTrackBrake(num_envs, **kwargs)
        self.num_envs = self.batch.num_envs
        self.single_action_space = self.batch.single_action_space
        self.single_observation_space = self.batch.single_observation_space
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.render_mode = None
        self.spec = None

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        """Reset all plants; ``seed`` int gives plant i the seed ``seed + i``."""
        if seed is not None:
            seeds = [seed + i for i in range(self.num_envs)] if isinstance(seed, int) else seed
            if len(seeds) != self.num_envs:
                raise ValueError(f"got {len(seeds)} seeds for {self.num_envs} plants")
            self.batch.seed(seeds)
        obs, infos = self.batch.reset_all()
        return obs, {"F_B_ref": np.array([d["F_B_ref"] for d in infos])}

    def step(self, actions):
        """Step every plant; finished plants are reset in the same step."""
        b = self.batch
        obs, reward, term, trunc, info = b.step(actions)
        if b.n_done:
            done = term | trunc
            idx = np.flatnonzero(done)
            final_obs = np.empty(self.num_envs, dtype=object)
            final_info = np.empty(self.num_envs, dtype=object)
            rows = idx.tolist()
            for i, inf, o in zip(rows, _split_rows(info, idx), obs[idx], strict=True):
                final_obs[i] = o
                inf["contract"] = b.contract(i)
                final_info[i] = inf
            obs[idx] = b.reset_rows(idx)[0]
            info["final_obs"], info["_final_obs"] = final_obs, done.copy()
            info["final_info"], info["_final_info"] = final_info, done.copy()
        return obs, reward, term, trunc, info

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to release."""


class TrackBrakeSB3VecEnv:
    """Stable-baselines3 ``VecEnv`` over :class:`BatchedTrackBrake`.

    Built lazily as a subclass of ``stable_baselines3.common.vec_env.VecEnv`` (so that
    importing :mod:`envs` does not import torch); use :func:`make_sb3_vec_env`.
    """

    def __new__(cls, num_envs: int = 1, seed: int | None = None, **kwargs: Any):
        return make_sb3_vec_env(num_envs, seed=seed, **kwargs)


_SB3_CLASS = None


def _sb3_class():
    global _SB3_CLASS
    if _SB3_CLASS is not None:
        return _SB3_CLASS
    from stable_baselines3.common.vec_env import VecEnv

    class _TrackBrakeSB3VecEnv(VecEnv):
        """SB3 VecEnv stepping N track-brake plants in one compiled call."""

        def __init__(self, num_envs: int, seed: int | None = None, **kwargs: Any):
            self.batch = BatchedTrackBrake(num_envs, **kwargs)
            super().__init__(num_envs, self.batch.single_observation_space,
                             self.batch.single_action_space)
            if seed is not None:
                self.seed(seed)
            self._actions = None

        def reset(self):
            seeds = list(self._seeds)
            if any(sd is not None for sd in seeds):
                self.batch.seed(seeds)
            obs, infos = self.batch.reset_all()
            self.reset_infos = infos
            self._reset_seeds()
            self._reset_options()
            return obs

        def step_async(self, actions) -> None:
            self._actions = actions

        def step_wait(self):
            b = self.batch
            obs, reward, term, trunc, info = b.step(self._actions)
            done = term | trunc
            rv, rd, ru, fb = (info[k].tolist() for k in ("r_vib", "r_def", "r_u", "F_B"))
            infos = [{"r_vib": rv[i], "r_def": rd[i], "r_u": ru[i], "F_B": fb[i]}
                     for i in range(self.num_envs)]
            if b.n_done:
                idx = np.flatnonzero(done)
                for i in idx.tolist():
                    infos[i]["terminal_observation"] = obs[i].copy()
                    infos[i]["contract"] = b.contract(i)
                    infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
                obs[idx], new_infos = b.reset_rows(idx)
                for i, inf in zip(idx.tolist(), new_infos, strict=True):
                    self.reset_infos[i] = inf
            return obs, reward.astype(np.float32), done, infos

        def close(self) -> None:
            pass

        def get_attr(self, attr_name: str, indices=None):
            target = self.batch.config if hasattr(self.batch.config, attr_name) else self.batch
            return [getattr(target, attr_name) for _ in self._get_indices(indices)]

        def set_attr(self, attr_name: str, value, indices=None) -> None:
            raise AttributeError(f"cannot set {attr_name!r} on a batched track-brake env")

        def env_method(self, method_name: str, *args, indices=None, **kwargs):
            raise AttributeError(f"batched track-brake env has no per-env method "
                                 f"{method_name!r}")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False for _ in self._get_indices(indices)]

        def _get_indices(self, indices):
            if indices is None:
                return range(self.num_envs)
            if isinstance(indices, int):
                return [indices]
            return indices

    _SB3_CLASS = _TrackBrakeSB3VecEnv
    return _SB3_CLASS


def make_sb3_vec_env(num_envs: int = 1, seed: int | None = None, **kwargs: Any):
    """Return a stable-baselines3 ``VecEnv`` of ``num_envs`` batched plants.

    ``seed`` gives plant i the seed ``seed + i`` at the first reset (as SB3 does).
    """
    return _sb3_class()(num_envs, seed=seed, **kwargs)


def make_vector_env(num_envs: int = 1, **kwargs: Any) -> TrackBrakeVectorEnv:
    """``vector_entry_point`` of the registered ids (``gymnasium.make_vec``)."""
    if kwargs.get("render_mode") is None:
        kwargs.pop("render_mode", None)
    max_steps = kwargs.pop("max_episode_steps", None)
    if max_steps is not None and kwargs.get("scenario", "constant") == "constant":
        dt = kwargs.get("dt", EnvConfig.dt)
        kwargs.setdefault("episode_time", max_steps * dt)
    return TrackBrakeVectorEnv(num_envs, **kwargs)


__all__ += ["INFO_KEYS", "make_sb3_vec_env", "make_vector_env"]
