"""Start of an episode: domain randomisation, start state, speed profile, demanded force.

Written once and used by the single and the batched environments, so that the same
seed gives the same episode in both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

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
        Demanded mean brake force (N): the steady brake force at the nominal command,
        one value (constant speed) or one per control period (braking).
    v_tab : numpy.ndarray or None
        Speed (m/s) during each control period of a braking episode (None: constant).
    n_steps : int
        Control periods until the episode ends (braking: standstill).
    z0 : numpy.ndarray
        Initial filter and accumulator states of the kernel (:mod:`envs.kernel`).
    draws : dict
        The sampled uncertain parameters and scenario draws.
    """

    x0: np.ndarray
    p: np.ndarray
    F_ref: np.ndarray
    v_tab: np.ndarray | None
    n_steps: int
    z0: np.ndarray
    draws: dict[str, Any]


@lru_cache(maxsize=64)
def _speed_table(v0: float, decel: float, dt: float, n: int) -> np.ndarray:
    k = np.arange(n)
    return np.maximum(v0 - decel * dt * k, 0.0)


def speed_table(setup: PlantSetup, decel: float | None = None) -> np.ndarray | None:
    """Speed (m/s) during each control period of a braking episode, None at constant v."""
    cfg = setup.config
    if cfg.scenario != "braking":
        return None
    dec = cfg.deceleration if decel is None else decel
    v0 = kmh_to_ms(cfg.braking_start_kmh)
    n = math.ceil(v0 / dec / cfg.dt - 1e-9)
    return _speed_table(v0, dec, cfg.dt, n)


def _steady(setup: PlantSetup, p: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    x, _, ok = newton_solve(setup.model, setup.op.x, setup.u_nom, p)
    if not ok or not np.all(np.isfinite(x)):
        x = setup.op.x.copy()
    names = setup.model.output_names
    y = np.asarray(setup.model.h(x, setup.u_nom, p)).ravel()
    F_c = np.array([y[names.index(n)] for n in setup.vib_names])
    return x, float(y[names.index("F_B")]), F_c


def _steady_grid(setup: PlantSetup, p: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Steady brake force on the speed grid (cached per setup and parameter vector: the
    discrete friction levels give a few distinct vectors)."""
    cache = setup.__dict__.setdefault("_steady_cache", {})
    key = (p.tobytes(), grid.tobytes())
    if key not in cache:
        if len(cache) > 64:
            cache.clear()
        cache[key] = setup.steady_F_B(p, grid[::-1])[::-1]
    return cache[key]


def sample_episode(setup: PlantSetup, rng: np.random.Generator) -> Episode:
    """Draw the episode's parameters, scenario and start state from ``rng``."""
    cfg = setup.config
    p, draws = setup.episode_params(rng)
    v_tab = speed_table(setup, draws.get("deceleration"))
    if v_tab is not None:
        p[setup.v_index] = v_tab[0]
    x_ss, F_ss, F_c_ss = _steady(setup, p)
    if v_tab is not None:
        grid = np.linspace(0.0, v_tab[0], _N_GRID)
        F_ref = np.interp(v_tab, grid, _steady_grid(setup, p, grid))
        n_steps = len(v_tab)
    else:
        F_ref = np.array([F_ss])
        n_steps = cfg.n_steps
    n_x = setup.model.n_states
    if cfg.start_on_limit_cycle and setup.lc_periodic and v_tab is None:
        k = int(rng.integers(len(setup.lc_states)))
        x0 = setup.lc_states[k] * (1.0 + cfg.init_noise * rng.uniform(-1.0, 1.0, n_x))
        mean0 = setup.lc_F_c_mean * (F_ref[0] / setup.op.outputs["F_B"])
    else:
        x0 = x_ss.copy()
        amp = setup.lc_states[:, 0].std() if setup.lc_periodic else 1e-3
        for name in setup.alpha_names:
            i = setup.model.state_names.index(name)
            x0[i] += cfg.init_noise * max(amp, 1e-3) * rng.uniform(-1.0, 1.0)
        mean0 = F_c_ss * (F_ref[0] / F_ss)
    lay = setup.layout
    z0 = np.zeros(lay.n_z)
    z0[:lay.n_v] = mean0
    return Episode(x0=np.ascontiguousarray(x0, dtype=float), p=p, F_ref=F_ref, v_tab=v_tab,
                   n_steps=n_steps, z0=z0, draws=draws)
