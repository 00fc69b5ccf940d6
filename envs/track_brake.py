"""Gymnasium environment: active damping of a magnetic track brake.

The plant is the one symbolic model of :mod:`plant.models` (README), integrated by
the compiled RK4 step of :mod:`envs.compiled`.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np

from envs.config import EnvConfig, PlantSetup, plant_setup
from envs.driver import NOISE_BLOCK, REC_HEAD, PeriodDriver
from envs.episode import Episode, sample_episode
from envs.errors import ActionError
from envs.reward import contract_summary
from plant.errors import unknown_choice

__all__ = ["NOISE_BLOCK", "TrackBrakeEnv", "add_noise", "measure_at"]


class TrackBrakeEnv(gym.Env):
    """Damp the self-excited frame vibration of a magnetic track brake.

    ## Description

    A magnetic track brake (single magnet, double magnet in series or parallel, or the
    four-magnet lever model) slides on the rail at constant speed or during a stop.
    Below about 25 km/h the negative friction slope and the inertial coupling of frame
    deflection, air gap and flux make a frame mode unstable; the brake then vibrates on
    a limit cycle (thesis ch. 4), and the mean brake force drops. The agent modulates
    the magnet voltages (one converter, or one per electrical loop) and/or the cylinder
    pressures (one valve, or one per magnet) to damp the vibration at the mean brake
    force the brake control unit demands (docs/envs.md has the id table).

    ## Action Space

    ``Box(-1, 1, (n_a,), float32)``: one normalised command per channel
    (``setup.cmd_names``: ``u_cmd``, ``u_cmd_<loop>``, ``p_cmd``, ``p_cmd_<m>``);
    command = nominal + a * span (voltage: u_src ± ``u_span``, default 0.5 u_src;
    pressure: the preset's nominal pressure ± ``p_span_bar``, default
    max(p_nom, p_max / 2)). The actuator models of :mod:`plant.actuators` enforce the
    limits (converter 0..180 V, lag 1 ms; cylinder 0..10 bar, valve time constant 30 ms,
    rate limit); ``info`` reports ``cmd``, the clipped ``cmd_applied`` and
    ``saturated``. Actions outside [-1, 1] are clipped; non-finite actions or a wrong
    shape raise :class:`envs.errors.ActionError`.

    ## Observation Space

    ``Box(-obs_clip, obs_clip, (n,), float32)``: measured signals, normalised as
    ``(signal - steady value) / scale`` with the scale = half the open-loop limit-cycle
    range (±1 is the uncontrolled vibration). ``observe="sensors"``: stop forces
    ``F_B_<m>``, loop currents ``i_<loop>``, strain gauges ``M_bend_<m>``,
    accelerometers ``acc_y_<m>``, actuator outputs; ``"legacy"``: the v0 set.
    ``sensor_noise`` (factor on the SI levels of :data:`plant.sensors.DEFAULT_NOISE`),
    ``obs_noise`` (normalised), ``sensor_period`` (sample-and-hold), ``obs_delay``,
    ``obs_stack``; ``full_state=True`` observes all states instead.

    ## Rewards

    Per control period (:mod:`envs.reward`, evaluated in the kernel of
    :mod:`envs.kernel`): ``r = r_vib + r_def + r_cmd + r_u (+ r_term)``: per-magnet
    oscillation of the brake force, deviation of its running mean from the demanded
    force (two-sided with ``reward="contract"``, the deficit only with ``"deficit"``),
    the running mean of the applied command deviation (contract), the effort, and
    ``-(remaining periods)`` once on lost integrity. ``info["contract"]`` at the end of
    an episode: F_B,eq against the demanded force and the mean command deviations.

    ## Starting State

    Constant speed with ``start_on_limit_cycle=True`` (default): a random phase of the
    open-loop limit cycle at ``speed_kmh``, each state scaled by
    ``1 + init_noise * U(-1, 1)``; otherwise (and when braking) the steady state of the
    episode's parameters with a random lever angle. Per episode the uncertain
    parameters (``randomize``), the friction level (``mu_levels``), the speed
    (``speed_range_kmh``) or the deceleration (``deceleration_range``) are drawn from
    the env's seeded RNG (``info["draws"]``).

    ## Episode End

    - Termination: non-finite state, |alpha_j| > ``alpha_max`` (lost integrity), or
      standstill at the end of a stop.
    - Truncation: ``episode_time`` elapsed (constant speed).

    ## Arguments

    ``gymnasium.make("mtb/TrackBrake-v1", **kwargs)`` with the fields of
    :class:`envs.config.EnvConfig`: ``model``, ``actuator`` (one of
    :data:`plant.actuation.ACTUATIONS`), ``scenario`` (``constant``, ``braking``),
    ``preset``, ``overrides``, ``design``, ``speed_kmh``, ``speed_range_kmh``,
    ``braking_start_kmh``, ``deceleration``, ``deceleration_range``, ``mu_levels``,
    ``randomize``, ``dt`` (2 ms), ``n_sub`` (2 RK4 substeps), ``episode_time`` (1 s),
    ``u_span``, ``p_span_bar``, ``actuator_params``, ``measurements``, ``observe``,
    ``full_state``, ``sensor_noise``, ``sensor_period``, ``obs_noise``, ``obs_delay``,
    ``obs_stack``, ``obs_clip``, ``init_noise``, ``start_on_limit_cycle``, ``reward``,
    ``w_vib`` (0.1), ``w_def`` (1), ``w_cmd`` (1), ``w_u`` (0.01), ``tau_mean`` (0.1 s),
    ``alpha_max`` (0.2 rad), ``use_cc``, ``render_mode``. Unknown arguments raise
    :class:`plant.errors.ParameterError` listing the valid ones.

    ## Version History

    - v1: harness actuations, realistic sensors, contract reward, randomised scenarios.
    - v0: common voltage or pressure, deficit reward, legacy measurements.
    """

    # an instance attribute of gymnasium.Env, so not a ClassVar
    metadata: dict[str, Any] = {"render_modes": ["human", "rgb_array"], "render_fps": 25}  # noqa: RUF012

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise unknown_choice("render_mode", render_mode, self.metadata["render_modes"],
                                 extra=" or None")
        self.config = EnvConfig.from_kwargs(kwargs)
        self.setup: PlantSetup = plant_setup(self.config)
        self.render_mode = render_mode
        s = self.setup
        cfg = self.config
        lay = s.layout
        self._n_a = lay.n_a
        self.action_space, self.observation_space = s.spaces()
        self._n_stack = int(cfg.obs_stack)
        self._hold = cfg.hold_steps
        self._noise = s.obs_noise_std if np.any(s.obs_noise_std > 0) else None
        # noise inside the kernel at every period (sample-and-hold draws it in Python at
        # the sample instants only)
        self._kernel_noise = self._noise is not None and self._hold == 1
        self._plain = self._hold == 1 and not cfg.obs_delay and self._n_stack == 1
        self._braking = cfg.scenario == "braking"
        # one plant's buffers and the one call of a control period (envs/driver.py)
        d = self._drv = PeriodDriver(s, 1, self._kernel_noise, self._braking,
                                     self._braking and not s.frame,
                                     cfg.n_steps if self._braking else 1)
        self._X, self._A, self._P, self._Z, self._K = d.X[0], d.A[0], d.P[0], d.Z[0], d.K[0]
        self._INFO = d.INFO[0]
        self._nblock = d.NB[0]
        self._REC = d.REC[:, 0]
        self._OBS32 = d.OBS32[0]
        self._i_cmd = len(REC_HEAD)
        self._stack: deque | None = None
        self._held: np.ndarray | None = None
        self._k = 0
        self._n_steps = cfg.n_steps
        self._v_tab: np.ndarray | None = None
        self._F_ref = np.zeros(1)
        self._episode: Episode | None = None
        self._delay: deque | None = None
        self._history: dict[str, deque] | None = None
        self._fig = None
        self._dt = cfg.dt
        self._v_index = s.v_index
        self._stepper = s.make_stepper()

    @property
    def _npos(self) -> int:
        """Position of the next sensor-noise sample in the block."""
        return int(self._drv.POS[0])

    @_npos.setter
    def _npos(self, value: int) -> None:
        self._drv.POS[0] = value

    # --- gymnasium API ------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode (see "Starting State"); returns ``(obs, info)``."""
        super().reset(seed=seed)
        if seed is not None:
            self._npos = NOISE_BLOCK  # a new generator: draw a new noise block
        ep = sample_episode(self.setup, self.np_random)
        self._episode = ep
        self._X[:] = ep.x0
        if self._stepper is not None:
            self._stepper.reset_rows()
        self._P[:] = ep.p
        self._Z[:] = ep.z0
        self._K[0] = ep.F_ref[0]
        self._k = 0
        self._n_steps = ep.n_steps
        self._v_tab = ep.v_tab
        self._F_ref = ep.F_ref
        d = self._drv
        d.KSTEP[0] = 0
        d.NSTEPS[0] = ep.n_steps
        if ep.v_tab is not None:
            d.VT[0, :ep.n_steps] = ep.v_tab
            d.FR[0, :ep.n_steps] = ep.F_ref
        obs = measure_at(self.setup, ep.x0, ep.p)
        self._held = None
        obs = self._sensed(obs, 0)
        self._delay = deque([obs] * (self.config.obs_delay + 1),
                            maxlen=self.config.obs_delay + 1)
        if self.render_mode is not None:
            self._history = {k: deque(maxlen=int(0.5 / self.config.dt))
                             for k in ("t", "F_B", "F_B_mean", "cmd")}
        info = {"t": 0.0, "F_B_ref": float(ep.F_ref[0]), "draws": dict(ep.draws)}
        if self._n_stack > 1:
            self._stack = deque([obs] * self._n_stack, maxlen=self._n_stack)
            obs = np.concatenate(self._stack)
        return obs, info

    def step(self, action):
        """Advance one control period; returns ``(obs, reward, terminated, truncated, info)``."""
        if self._episode is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        A = self._A
        if type(action) is np.ndarray and action.shape == A.shape:
            A[:] = action
        else:
            A[:] = self._check_shape(action)
        if self._stepper is not None:
            if self._v_tab is not None:
                k = min(self._k, self._n_steps - 1)
                self._P[self._v_index] = self._v_tab[k]
                self._K[0] = self._F_ref[k]
            self._frame_step(action)
        if self._drv.drive() < 0:
            self._redrive(action)
        rec = self._REC.tolist()
        self._k += 1
        obs = self._OBS32.copy()  # zeros once integrity is lost
        terminated = rec[4] > 0.5
        truncated = rec[5] > 0.5
        if not self._plain:
            if not self._kernel_noise:
                obs = self._sensed(obs, self._k)
            if self.config.obs_delay:
                self._delay.append(obs)
                obs = self._delay[0]
            if self._n_stack > 1:
                self._stack.append(obs)
                obs = np.concatenate(self._stack)
        i = self._i_cmd
        na = self._n_a
        if na == 1:
            cmd, applied = rec[i], rec[i + 1]
        else:
            c = self._REC[i:i + 2 * na].copy()
            cmd, applied = c[:na], c[na:]
        info = {
            "t": rec[12], "F_B": rec[6], "F_B_mean": rec[7], "F_B_ref": rec[13],
            "cmd": cmd, "cmd_applied": applied, "saturated": rec[3] > 0.5,
            "r_vib": rec[8], "r_def": rec[9], "r_cmd": rec[10], "r_u": rec[11],
            "r_term": rec[1],
        }
        if terminated or truncated:
            s = self.setup
            info["contract"] = contract_summary(self._Z, s.layout, self._k, self._dt,
                                                s.cmd_names)
        if self._history is not None:
            h = self._history
            h["t"].append(info["t"])
            h["F_B"].append(rec[6])
            h["F_B_mean"].append(rec[7])
            h["cmd"].append(self._REC[i + na:i + 2 * na].copy())
            if self.render_mode == "human":
                self.render()
        return obs, rec[0], terminated, truncated, info

    def _redrive(self, action) -> None:
        """The driver asked for a new noise block (then drive again) or found a
        non-finite action (raise)."""
        d = self._drv
        rc = -2
        while rc == -2:
            self._nblock[...] = self.np_random.standard_normal(self._nblock.shape)
            d.POS[0] = 0
            rc = self._drv.drive()
        if rc == -3:
            raise ActionError(f"action {np.asarray(action).tolist()!r} is not finite; "
                              "expected numbers in [-1, 1]")
        if rc < 0:  # pragma: no cover - the generated code does not fail
            raise RuntimeError("compiled control period failed")

    def render(self):
        """Plot the recent brake force, its mean and the commands (last 0.5 s)."""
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

    def measured(self) -> np.ndarray:
        """The true (noise-free, unnormalised, SI) measured signals at the current state,
        in the order of ``setup.meas_names``, with the last commands applied."""
        s = self.setup
        u = s.u_nom.copy()
        if self._k > 0:
            na = self._n_a
            u[list(s.cmd_idx)] = self._INFO[8:8 + na]
        return np.asarray(s.meas_fn(self._X, u, self._P)).ravel()

    @property
    def params_vector(self) -> np.ndarray:
        """Packed parameter vector of the running episode."""
        return self._P.copy()

    def _frame_step(self, action) -> None:
        """Frame: advance the state over the period with the implicit batched step (the
        kernel then evaluates sensors and reward at the new state)."""
        if not np.all(np.isfinite(self._A)):
            raise ActionError(f"action {np.asarray(action).tolist()!r} is not finite; "
                              "expected numbers in [-1, 1]")
        U = self.setup.command_inputs(self._A)
        self._X[:] = self.setup.frame_advance(self._stepper, self._X[None, :], U,
                                              self._P[None, :])[0]

    def _check_shape(self, action) -> np.ndarray:
        arr = np.asarray(action, dtype=float)
        na = self._n_a
        if arr.shape == () and na == 1:
            arr = arr.reshape(1)
        if arr.shape != (na,):
            raise ActionError(
                f"action has shape {arr.shape}; expected ({na},) (normalised commands in "
                f"[-1, 1] for {', '.join(self.setup.cmd_names)})"
            )
        return arr

    def _sensed(self, obs: np.ndarray, k: int) -> np.ndarray:
        """Sensor noise, then sample-and-hold at the sensor period."""
        if self._hold > 1 and self._held is not None and k % self._hold:
            return self._held.copy()
        if self._noise is not None:
            d = self._drv
            if d.POS[0] >= NOISE_BLOCK:
                self._nblock[...] = self.np_random.standard_normal(self._nblock.shape)
                d.POS[0] = 0
            obs = add_noise(obs, self._noise, self._nblock[d.POS[0]], self.config.obs_clip)
            d.POS[0] += 1
        self._held = obs
        return obs


def add_noise(obs: np.ndarray, std: np.ndarray, z: np.ndarray, clip: float) -> np.ndarray:
    """``obs + std * z`` clipped to ±``clip`` (float32), for the single and batched envs."""
    out = obs + std * z
    np.minimum(out, clip, out=out)
    np.maximum(out, -clip, out=out)
    return out.astype(np.float32)


def measure_at(setup: PlantSetup, x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Normalised, clipped, noise-free observation (float32) of the state ``x`` at the
    nominal commands (as the kernel; :func:`envs.kernel.obs_function`)."""
    xb, pb, ob, call = setup.obs_eval
    xb[:] = x
    pb[:] = p
    call()
    return ob.astype(np.float32)
