"""Gymnasium environment: active damping of a magnetic track brake.

The plant is the one symbolic model of :mod:`plant.models` (README), integrated by
the compiled RK4 step of :mod:`envs.compiled`.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.config import EnvConfig, PlantSetup, plant_setup
from envs.episode import Episode, sample_episode, speed_table
from envs.errors import ActionError
from envs.reward import ema_gain, mean_update, reward_terms

__all__ = ["TrackBrakeEnv"]


class TrackBrakeEnv(gym.Env):
    """Damp the self-excited frame vibration of a magnetic track brake.

    ## Description

    A magnetic track brake (single magnet, double magnet in series or parallel, or the
    four-magnet lever model) slides on the rail at constant speed or during a braking
    manoeuvre. Below about 25 km/h the negative friction slope and the inertial coupling
    of frame deflection, air gap and flux make the 26 Hz frame mode unstable; the brake
    then vibrates on a limit cycle (thesis ch. 4), and the mean brake force drops by about
    a quarter. The agent modulates the magnet voltage or the actuation-cylinder pressure
    to damp the vibration and win the brake force back.

    ## Action Space

    ``Box(-1, 1, (1,), float32)``: the normalised command ``a``. The actuator command is
    ``nominal + a * span``:

    | actuator   | command | nominal (default)           | span (default)     | unit |
    |------------|---------|-----------------------------|--------------------|------|
    | `voltage`  | u_cmd   | u_src of the preset (100 V) | `u_span` = 0.5 u_src | V  |
    | `pressure` | p_cmd   | p for the preset's F_cyl    | `p_span_bar` = 5   | bar  |

    (ch. 4 preset: F_cyl = 0 N needs 1.8 bar against the return springs; the default
    pressure span is max(p_nom, p_max / 2).)

    The actuator models of :mod:`plant.actuators` enforce the limits (hard clips in the
    model: converter 0..u_max = 180 V with lag T_conv = 1 ms; cylinder 0..p_max = 10 bar
    with valve time constant T_p = 30 ms and a rate limit; ``info`` reports ``cmd``, the
    clipped ``cmd_applied`` and ``saturated``). The cylinder force (2.1) adds to the
    normal force of every magnet. Actions outside [-1, 1] are clipped; non-finite
    actions or a wrong shape raise :class:`envs.errors.ActionError`.

    ## Observation Space

    ``Box(-obs_clip, obs_clip, (n,), float32)``: measured signals, normalised as
    ``(signal - steady value) / scale`` with the scale = half the open-loop limit-cycle
    range (so ±1 is the uncontrolled vibration), clipped to ``±obs_clip``. Default
    measurements (:mod:`plant.sensors`): the stop (brake) force ``F_B`` (N), the
    coil/loop currents ``i...`` (A), the strain-gauge bending moments ``M_bend...`` (N m)
    and the actuator output ``u_conv`` (V) or ``p_cyl`` (Pa). ``obs_noise`` adds white
    noise (in normalised units), ``obs_delay`` delays the observation by whole control
    periods, ``obs_stack = k`` concatenates the last k observations (oldest first) so a
    memoryless policy sees rates. ``full_state=True`` observes all states (alpha rad,
    omega rad/s, phi Wb, actuator state) instead, for baselines.

    ## Rewards

    Per control period (:mod:`envs.reward`): ``r = r_vib + r_def + r_u (+ r_term)`` with

    - ``r_vib = -w_vib Σ_j ((F_B,j - F̄_B,j) / F_B,ref)²``, the oscillating part of the
      brake force of each magnet j (the total for one magnet; per magnet because in
      asymmetric modes the magnets' forces cancel in the total),
    - ``r_def = -w_def max(0, (F_B,ref - Σ_j F̄_B,j) / F_B,ref)``, the brake-force deficit
      of the running mean (low-pass, ``tau_mean``) against the steady value F_B,ref,
    - ``r_u = -w_u a²``, the actuator effort,
    - ``r_term = -(remaining periods)`` once, on termination by lost integrity,

    every term reported in ``info``. On the open-loop limit cycle of the default
    single-magnet env r ≈ -0.77 per period (r_vib ≈ -0.53, r_def ≈ -0.24).

    ## Starting State

    With ``start_on_limit_cycle=True`` (default) a random phase of the open-loop limit
    cycle (precomputed once per configuration), each state scaled by
    ``1 + init_noise * U(-1, 1)``; otherwise the steady state of the episode's parameters
    with a random lever angle of ``init_noise`` times the limit-cycle amplitude. Per
    episode the uncertain parameters (``randomize``, default: friction slope k_mu and
    mu_G ±10-20 % for the linear law, the friction level factor between Table 2.2's low
    and high for the fit law) are drawn from the env's seeded RNG.

    ## Episode End

    - Termination: non-finite state, or |alpha_j| > ``alpha_max`` (lost integrity: the
      magnet has left the rail), or standstill at the end of a braking manoeuvre.
    - Truncation: ``episode_time`` elapsed (constant speed); ``max_episode_steps`` of the
      registration is the same number of periods.

    ## Arguments

    ``gymnasium.make("mtb/TrackBrake-v0", **kwargs)`` with

    - ``model``: ``single``, ``double-series``, ``double-parallel`` (and every model in
      :data:`plant.models.MODEL_NAMES`, e.g. ``four-magnet-lever`` when registered),
    - ``actuator``: ``voltage`` or ``pressure``,
    - ``scenario``: ``constant`` (at ``speed_kmh``, default 7.2 km/h) or ``braking``
      (``braking_start_kmh`` = 43.2 km/h to standstill at ``deceleration`` m/s²),
    - ``preset`` (default ``thesis-ch4``, ``thesis-ch5`` for braking), ``overrides``
      (dict of parameter overrides), ``design``,
    - ``dt`` = 0.002 s control period, ``n_sub`` = 2 RK4 substeps, ``episode_time`` = 1 s,
    - ``u_span`` (V), ``p_span_bar`` (bar), ``actuator_params`` (dict of fields of
      :class:`plant.actuators.VoltageSupply` / :class:`plant.actuators.PneumaticCylinder`),
    - ``measurements`` (output/state names), ``full_state``, ``obs_noise``,
      ``obs_delay``, ``obs_stack``, ``obs_clip``,
    - ``randomize`` (dict name -> (low, high)), ``init_noise``, ``start_on_limit_cycle``,
    - ``w_vib`` = 0.1, ``w_def`` = 1, ``w_u`` = 0.01, ``tau_mean`` = 0.1 s,
      ``alpha_max`` = 0.2 rad,
    - ``use_cc``: compile the step to C (default when a compiler exists),
    - ``render_mode``: ``rgb_array`` or ``human``.

    Unknown arguments raise :class:`plant.errors.ParameterError` listing the valid ones.

    ## Version History

    - v0: initial version.
    """

    metadata: ClassVar[dict] = {"render_modes": ["human", "rgb_array"], "render_fps": 25}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is unknown; expected one of "
                f"{self.metadata['render_modes']} or None"
            )
        self.config = EnvConfig.from_kwargs(kwargs)
        self.setup: PlantSetup = plant_setup(self.config)
        self.render_mode = render_mode
        s = self.setup
        cfg = self.config
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.observation_space = spaces.Box(-cfg.obs_clip, cfg.obs_clip, (s.n_obs,),
                                            np.float32)
        self._n_meas = len(s.meas_names)
        self._X = s.op.x.copy()
        self._U = s.u_nom.copy()
        self._P = s.p_nom.copy()
        self._Xn = np.zeros_like(self._X)
        self._Y = np.zeros(len(s.y_names))
        self._call = s.step.bind(self._X, self._U, self._P, self._Xn, self._Y)
        nv = self._nv = len(s.vib_names)
        self._meas = self._Y[1 + nv:1 + nv + self._n_meas]
        self._Fc = self._Y[1:1 + nv]
        self._obs_tmp = np.zeros(self._n_meas)
        self._n_stack = int(cfg.obs_stack)
        self._stack: deque | None = None
        self._inv_scale = 1.0 / s.obs_scale
        self._gain = ema_gain(cfg.dt, cfg.tau_mean)
        self._v_tab = speed_table(s)
        self._cmd_i = s.cmd_index[1]
        self._alpha_idx = s.alpha_idx
        self._n_steps = cfg.n_steps
        self._k = 0
        self._mean = 0.0
        self._episode: Episode | None = None
        self._delay: deque | None = None
        self._history: dict[str, deque] | None = None
        self._fig = None

    # --- gymnasium API ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode (see "Starting State"); returns ``(obs, info)``."""
        super().reset(seed=seed)
        ep = sample_episode(self.setup, self.np_random)
        self._episode = ep
        self._X[:] = ep.x0
        self._P[:] = ep.p
        self._U[:] = self.setup.u_nom
        self._k = 0
        self._mean = float(ep.mean0[0]) if self._nv == 1 else ep.mean0.copy()
        self._F_ref = ep.F_ref
        self._F_ref0 = float(ep.F_ref[0])
        # measurements at the start state: evaluate outputs without advancing time
        y0 = self._outputs_at(ep.x0)
        self._Y[:] = y0
        obs = self._normalise(y0[1 + self._nv:1 + self._nv + self._n_meas])
        self._delay = deque([obs] * (self.config.obs_delay + 1),
                            maxlen=self.config.obs_delay + 1)
        if self.render_mode is not None:
            self._history = {k: deque(maxlen=int(0.5 / self.config.dt))
                             for k in ("t", "F_B", "F_B_mean", "cmd")}
        info = {"t": 0.0, "F_B_ref": self._F_ref0, "draws": dict(ep.draws)}
        obs = self._noisy(obs)
        if self._n_stack > 1:
            self._stack = deque([obs] * self._n_stack, maxlen=self._n_stack)
            obs = np.concatenate(self._stack)
        return obs, info

    def step(self, action):
        """Advance one control period; returns ``(obs, reward, terminated, truncated, info)``."""
        if self._episode is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        a = self._check_action(action)
        s = self.setup
        cmd = s.cmd_nom + a * s.cmd_span
        # the actuator model clips the command to its limits; report the clipped value
        applied = s.cmd_hi if cmd > s.cmd_hi else (s.cmd_lo if cmd < s.cmd_lo else cmd)
        self._U[self._cmd_i] = cmd
        k = self._k
        if self._v_tab is not None:
            self._P[s.v_index] = self._v_tab[k]
            F_ref = float(self._F_ref[k])
        else:
            F_ref = self._F_ref0
        self._call()
        self._X[:] = self._Xn
        k += 1
        self._k = k
        y = self._Y
        F_B = float(y[0])
        F_c = F_B if self._nv == 1 else self._Fc.copy()
        mean_c = mean_update(self._mean, F_c, self._gain)
        self._mean = mean_c
        mean = mean_c if self._nv == 1 else float(mean_c.sum())
        cfg = self.config
        r_vib, r_def, r_u = reward_terms(F_c, mean_c, F_ref, a * a, cfg.w_vib, cfg.w_def,
                                         cfg.w_u, self._nv > 1)
        r_vib, r_def = float(r_vib), float(r_def)
        finite = math.isfinite(float(self._Xn.sum())) and math.isfinite(F_B)
        intact = finite and all(abs(float(y[i])) <= cfg.alpha_max for i in self._alpha_idx)
        r_term = 0.0
        if not intact:
            r_term = -float(self._n_steps - k + 1)
            obs = np.zeros(self._n_meas, np.float32)
            reward = r_term
            if not finite:
                r_vib = r_def = 0.0
            else:
                reward += r_vib + r_def + r_u
            terminated = True
        else:
            obs = self._normalise(self._meas)
            reward = r_vib + r_def + r_u
            terminated = self._v_tab is not None and k >= self._n_steps
        truncated = (not terminated) and k >= self._n_steps
        if self.config.obs_delay:
            self._delay.append(obs)
            obs = self._delay[0]
        info = {
            "t": k * cfg.dt, "F_B": F_B, "F_B_mean": mean, "F_B_ref": F_ref,
            "cmd": cmd, "cmd_applied": applied, "saturated": applied != cmd,
            "r_vib": r_vib, "r_def": r_def, "r_u": r_u, "r_term": r_term,
        }
        if self._history is not None:
            h = self._history
            h["t"].append(info["t"])
            h["F_B"].append(F_B)
            h["F_B_mean"].append(mean)
            h["cmd"].append(applied)
            if self.render_mode == "human":
                self.render()
        obs = self._noisy(obs)
        if self._n_stack > 1:
            self._stack.append(obs)
            obs = np.concatenate(self._stack)
        return obs, float(reward), terminated, truncated, info

    def render(self):
        """Plot the recent brake force, its mean and the command (last 0.5 s)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        from envs.render import render_history

        img, self._fig = render_history(self._history or {}, self.setup, self._fig,
                                        self.render_mode)
        return img

    def close(self) -> None:
        """Release the figure."""
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None

    # --- helpers ------------------------------------------------------------------------
    @property
    def state(self) -> np.ndarray:
        """Current plant state (SI units, order of ``setup.model.state_names``)."""
        return self._X.copy()

    @property
    def params_vector(self) -> np.ndarray:
        """Packed parameter vector of the running episode."""
        return self._P.copy()

    def _check_action(self, action) -> float:
        if type(action) is np.ndarray and action.shape == (1,):
            a = float(action[0])
        else:
            arr = np.asarray(action, dtype=float)
            if arr.shape not in ((1,), ()):
                raise ActionError(
                    f"action has shape {arr.shape}; expected (1,) (normalised command in "
                    "[-1, 1])"
                )
            a = float(arr.reshape(-1)[0])
        if not math.isfinite(a):
            raise ActionError(f"action {a!r} is not finite; expected a number in [-1, 1]")
        return 1.0 if a > 1.0 else (-1.0 if a < -1.0 else a)

    def _normalise(self, meas: np.ndarray) -> np.ndarray:
        t = self._obs_tmp
        np.subtract(meas, self.setup.obs_offset, out=t)
        np.multiply(t, self._inv_scale, out=t)
        c = self.config.obs_clip
        np.minimum(t, c, out=t)
        np.maximum(t, -c, out=t)
        return t.astype(np.float32)

    def _noisy(self, obs: np.ndarray) -> np.ndarray:
        sd = self.config.obs_noise
        if sd > 0:
            c = self.config.obs_clip
            obs = np.clip(obs + sd * self.np_random.standard_normal(obs.shape), -c, c)
            return obs.astype(np.float32)
        return obs

    def _outputs_at(self, x: np.ndarray) -> np.ndarray:
        s = self.setup
        model = s.model
        vals = np.asarray(model.h(x, self._U, self._P)).ravel()
        out = []
        for n in s.y_names:
            if n in model.outputs:
                out.append(vals[model.output_names.index(n)])
            else:
                out.append(x[model.state_names.index(n)])
        return np.asarray(out)
