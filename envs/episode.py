"""Start of an episode: domain randomisation, start state and brake-force reference.

Written once and used by the single and the batched environments, so that the same
seed gives the same episode in both.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from envs.config import PlantSetup
from plant.operating_point import newton_solve
from plant.units import kmh_to_ms

__all__ = ["Episode", "sample_episode", "speed_table"]

_N_GRID = 25


@dataclass
class Episode:
    """Initial conditions of one episode.

    Attributes
    ----------
    x0 : numpy.ndarray
        Start state.
    p : numpy.ndarray
        Packed parameter vector of the episode (randomised).
    F_ref : numpy.ndarray
        Steady brake force at the nominal command (N): one value (constant speed) or one
        per control period (braking).
    mean0 : numpy.ndarray
        Initial running means of the per-magnet brake forces (N).
    draws : dict of str to float
        The sampled uncertain parameters.
    """

    x0: np.ndarray
    p: np.ndarray
    F_ref: np.ndarray
    mean0: np.ndarray
    draws: dict


@lru_cache(maxsize=32)
def _speed_table(v0: float, decel: float, dt: float, n: int) -> np.ndarray:
    k = np.arange(n)
    return np.maximum(v0 - decel * dt * k, 0.0)


def speed_table(setup: PlantSetup) -> np.ndarray | None:
    """Speed (m/s) during each control period of a braking episode, None at constant v."""
    cfg = setup.config
    if cfg.scenario != "braking":
        return None
    return _speed_table(kmh_to_ms(cfg.braking_start_kmh), cfg.deceleration, cfg.dt,
                        cfg.n_steps)


def _steady(setup: PlantSetup, p: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    x, _, ok = newton_solve(setup.model, setup.op.x, setup.u_nom, p)
    if not ok or not np.all(np.isfinite(x)):
        x = setup.op.x.copy()
    names = setup.model.output_names
    y = np.asarray(setup.model.h(x, setup.u_nom, p)).ravel()
    F_c = np.array([y[names.index(n)] for n in setup.vib_names])
    return x, float(y[names.index("F_B")]), F_c


def sample_episode(setup: PlantSetup, rng: np.random.Generator) -> Episode:
    """Draw the episode's parameters and start state from ``rng``."""
    cfg = setup.config
    p, draws = setup.episode_params(rng)
    x_ss, F_ss, F_c_ss = _steady(setup, p)
    v_tab = speed_table(setup)
    if v_tab is not None:
        grid = np.linspace(0.0, v_tab[0], _N_GRID)
        F_grid = setup.steady_F_B(p, grid[::-1])[::-1]
        F_ref = np.interp(v_tab, grid, F_grid)
    else:
        F_ref = np.array([F_ss])
    n_x = setup.model.n_states
    if cfg.start_on_limit_cycle and setup.lc_periodic:
        k = int(rng.integers(len(setup.lc_states)))
        x0 = setup.lc_states[k] * (1.0 + cfg.init_noise * rng.uniform(-1.0, 1.0, n_x))
        mean0 = setup.lc_F_c_mean.copy()
    else:
        x0 = x_ss.copy()
        amp = setup.lc_states[:, 0].std() if setup.lc_periodic else 1e-3
        for name in setup.model.state_names:
            if name.startswith("alpha"):
                i = setup.model.state_names.index(name)
                x0[i] += cfg.init_noise * max(amp, 1e-3) * rng.uniform(-1.0, 1.0)
        mean0 = F_c_ss * (F_ref[0] / F_ss)
    return Episode(x0=np.ascontiguousarray(x0, dtype=float), p=p, F_ref=F_ref,
                   mean0=np.asarray(mean0, dtype=float), draws=draws)
