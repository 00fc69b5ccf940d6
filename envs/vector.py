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

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs.config import EnvConfig, plant_setup
from envs.episode import sample_episode, speed_table
from envs.errors import ActionError
from envs.reward import ema_gain, mean_update, reward_terms

__all__ = ["BatchedTrackBrake", "TrackBrakeSB3VecEnv", "TrackBrakeVectorEnv"]

INFO_KEYS = ("t", "F_B", "F_B_mean", "F_B_ref", "cmd", "cmd_applied", "saturated",
             "r_vib", "r_def", "r_u", "r_term")
"""Per-step info entries (arrays over the plants)."""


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
        self.single_action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.single_observation_space = spaces.Box(-cfg.obs_clip, cfg.obs_clip, (s.n_obs,),
                                                   np.float32)
        self.X = np.tile(s.op.x, (n, 1))
        self.U = np.tile(s.u_nom, (n, 1))
        self.P = np.tile(s.p_nom, (n, 1))
        self.Xn = np.zeros_like(self.X)
        self.Y = np.zeros((n, len(s.y_names)))
        self._call = s.step.bind(self.X, self.U, self.P, self.Xn, self.Y)
        self._nm = len(s.meas_names)
        self._nv = len(s.vib_names)
        self._inv_scale = 1.0 / s.obs_scale
        self._gain = ema_gain(cfg.dt, cfg.tau_mean)
        self._v_tab = speed_table(s)
        self._cmd_i = s.cmd_index[1]
        self._alpha_idx = list(s.alpha_idx)
        self._n_steps = cfg.n_steps
        self.k = np.zeros(n, dtype=np.int64)
        self.mean = np.zeros((n, len(s.vib_names)))
        n_ref = self._n_steps if self._v_tab is not None else 1
        self.F_ref = np.ones((n, n_ref))
        self.rngs: list[np.random.Generator] = [seeding.np_random(None)[0] for _ in range(n)]
        self.delay = np.zeros((n, cfg.obs_delay + 1, s.n_meas), np.float32)
        self.stack = np.zeros((n, int(cfg.obs_stack), s.n_meas), np.float32)
        self._rows = np.arange(n)
        self.draws: list[dict] = [{} for _ in range(n)]

    # --- episodes -----------------------------------------------------------------------
    def seed(self, seeds) -> None:
        """Re-seed plant i's RNG with ``seeds[i]`` (None: fresh entropy)."""
        for i, sd in enumerate(seeds):
            self.rngs[i] = seeding.np_random(sd)[0]

    def reset_one(self, i: int) -> tuple[np.ndarray, dict]:
        """Start a new episode of plant ``i``; returns its observation and info."""
        s = self.setup
        ep = sample_episode(s, self.rngs[i])
        self.X[i] = ep.x0
        self.P[i] = ep.p
        self.U[i] = s.u_nom
        self.k[i] = 0
        self.mean[i] = ep.mean0
        self.F_ref[i] = ep.F_ref
        self.draws[i] = dict(ep.draws)
        x0 = self.X[i:i + 1].copy()
        y0 = self._outputs_at(x0, i)
        self.Y[i] = y0
        obs = self._normalise(y0[None, 1 + self._nv:1 + self._nv + self._nm])[0]
        self.delay[i] = obs
        info = {"t": 0.0, "F_B_ref": float(ep.F_ref[0]), "draws": dict(ep.draws)}
        self.stack[i] = self._noisy_row(obs, i)
        return self.stack[i].reshape(-1).copy(), info

    def reset_all(self) -> tuple[np.ndarray, list[dict]]:
        """Reset every plant."""
        obs = np.zeros((self.num_envs, self.setup.n_obs), np.float32)
        infos = []
        for i in range(self.num_envs):
            obs[i], info = self.reset_one(i)
            infos.append(info)
        return obs, infos

    # --- stepping -----------------------------------------------------------------------
    def check_actions(self, actions) -> np.ndarray:
        """Validate ``actions`` (shape (N, 1) or (N,)) and clip them to [-1, 1]."""
        a = np.asarray(actions, dtype=float)
        if a.shape == (self.num_envs,):
            a = a[:, None]
        if a.shape != (self.num_envs, 1):
            raise ActionError(
                f"actions have shape {a.shape}; expected ({self.num_envs}, 1) "
                "(one normalised command in [-1, 1] per plant)"
            )
        if not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.isfinite(a[:, 0])).tolist()
            raise ActionError(f"actions of plant(s) {bad} are not finite")
        return np.minimum(np.maximum(a[:, 0], -1.0), 1.0)

    def step(self, actions):
        """Advance every plant one period (no reset); returns obs, r, term, trunc, info."""
        a = self.check_actions(actions)
        s = self.setup
        cfg = self.config
        cmd = s.cmd_nom + a * s.cmd_span
        applied = np.minimum(np.maximum(cmd, s.cmd_lo), s.cmd_hi)
        self.U[:, self._cmd_i] = cmd
        k = self.k
        if self._v_tab is not None:
            kc = np.minimum(k, self._n_steps - 1)
            self.P[:, s.v_index] = self._v_tab[kc]
            F_ref = self.F_ref[self._rows, kc]
        else:
            F_ref = self.F_ref[:, 0]
        self._call()
        self.X[...] = self.Xn
        k += 1
        F_B = self.Y[:, 0].copy()
        nv = self._nv
        F_c = self.Y[:, 1:1 + nv].copy()
        mean_c = mean_update(self.mean, F_c, self._gain)
        self.mean = mean_c
        mean = mean_c[:, 0] if nv == 1 else mean_c.sum(axis=-1)
        if nv == 1:
            r_vib, r_def, r_u = reward_terms(F_c[:, 0], mean, F_ref, a * a, cfg.w_vib,
                                             cfg.w_def, cfg.w_u)
        else:
            r_vib, r_def, r_u = reward_terms(F_c, mean_c, F_ref, a * a, cfg.w_vib, cfg.w_def,
                                             cfg.w_u, per_magnet=True)
        finite = np.isfinite(self.Xn.sum(axis=1)) & np.isfinite(F_B)
        with np.errstate(invalid="ignore"):
            intact = finite & np.all(np.abs(self.Y[:, self._alpha_idx]) <= cfg.alpha_max,
                                     axis=1)
        obs = self._normalise(self.Y[:, 1 + nv:1 + nv + self._nm])
        reward = r_vib + r_def + r_u
        r_term = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        if not intact.all():
            broken = ~intact
            r_term[broken] = -(self._n_steps - k[broken] + 1).astype(float)
            r_vib = np.where(finite, r_vib, 0.0)
            r_def = np.where(finite, r_def, 0.0)
            reward = np.where(finite, r_term + (r_vib + r_def + r_u), r_term)
            obs[broken] = 0.0
            terminated |= broken
        if self._v_tab is not None:
            terminated |= k >= self._n_steps
        truncated = ~terminated & (k >= self._n_steps)
        if cfg.obs_delay:
            self.delay[:, :-1] = self.delay[:, 1:]
            self.delay[:, -1] = obs
            obs = self.delay[:, 0].copy()
        if cfg.obs_noise > 0:
            for i in range(self.num_envs):
                obs[i] = self._noisy_row(obs[i], i)
        if cfg.obs_stack > 1:
            self.stack[:, :-1] = self.stack[:, 1:]
            self.stack[:, -1] = obs
            obs = self.stack.reshape(self.num_envs, -1).copy()
        info = {
            "t": k * cfg.dt, "F_B": F_B, "F_B_mean": mean.copy(), "F_B_ref": F_ref,
            "cmd": cmd, "cmd_applied": applied, "saturated": applied != cmd,
            "r_vib": r_vib, "r_def": r_def, "r_u": r_u, "r_term": r_term,
        }
        return obs, reward.astype(float), terminated, truncated, info

    # --- helpers ------------------------------------------------------------------------
    def _normalise(self, meas: np.ndarray) -> np.ndarray:
        t = np.subtract(meas, self.setup.obs_offset)
        np.multiply(t, self._inv_scale, out=t)
        c = self.config.obs_clip
        np.minimum(t, c, out=t)
        np.maximum(t, -c, out=t)
        return t.astype(np.float32)

    def _noisy_row(self, obs: np.ndarray, i: int) -> np.ndarray:
        sd = self.config.obs_noise
        if sd > 0:
            c = self.config.obs_clip
            out = np.clip(obs + sd * self.rngs[i].standard_normal(obs.shape), -c, c)
            return out.astype(np.float32)
        return obs

    def _outputs_at(self, x: np.ndarray, i: int) -> np.ndarray:
        s = self.setup
        model = s.model
        vals = np.asarray(model.h(x[0], self.U[i], self.P[i])).ravel()
        return np.asarray([vals[model.output_names.index(n)] if n in model.outputs
                           else x[0, model.state_names.index(n)] for n in s.y_names])


def _split_info(info: dict, i: int) -> dict:
    return {k: (v[i].item() if isinstance(v, np.ndarray) else v[i]) for k, v in info.items()}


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

    metadata: ClassVar[dict] = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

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
        done = term | trunc
        if done.any():
            idx = np.flatnonzero(done)
            final_obs = np.empty(self.num_envs, dtype=object)
            final_info = np.empty(self.num_envs, dtype=object)
            for i in idx:
                final_obs[i] = obs[i].copy()
                final_info[i] = _split_info(info, i)
                obs[i], _ = b.reset_one(int(i))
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
            for i in np.flatnonzero(done):
                infos[i]["terminal_observation"] = obs[i].copy()
                infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
                obs[i], self.reset_infos[i] = b.reset_one(int(i))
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
