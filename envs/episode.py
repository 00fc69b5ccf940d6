"""Start of an episode: domain randomisation, start state, speed profile, demanded force.

Written once and used by the single and the batched environments, so that the same
seed gives the same episode in both.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from envs.config import PlantSetup
from plant.units import kmh_to_ms

__all__ = ["Episode", "interp_rows", "sample_episode", "speed_table"]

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


_N_SPEED_TABLE = 81


def _solve_steady(setup: PlantSetup, p: np.ndarray, x0: np.ndarray
                  ) -> tuple[np.ndarray, float, np.ndarray]:
    x, ok = setup.steady_solve(x0, p)
    if not ok:
        x = setup.op.x.copy()
    names = setup.model.output_names
    y = np.asarray(setup.model.h(x, setup.u_nom, p)).ravel()
    F_c = np.array([y[names.index(n)] for n in setup.vib_names])
    return x, float(y[names.index("F_B")]), F_c


def _cache(setup: PlantSetup, name: str) -> dict:
    cache = setup.__dict__.setdefault(name, {})
    if len(cache) > 64:
        cache.clear()
    return cache


def _steady(setup: PlantSetup, p: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """Steady state, brake force and per-magnet forces of the episode's plant at the
    nominal commands.

    Cached per setup: exactly per parameter vector (the discrete friction levels give a
    few distinct vectors), and with ``speed_range_kmh`` as a table over 81 speeds across
    the range per remaining parameter vector (continued in the speed from the nominal
    steady state), interpolated linearly at the episode's speed (the steady brake force
    varies smoothly with v: the interpolation error is below 1e-5 relative on the
    0.25 km/h grid of the default 5-25 km/h range).
    """
    cfg = setup.config
    if cfg.speed_range_kmh is None:
        cache = _cache(setup, "_steady_exact")
        key = p.tobytes()
        if key not in cache:
            cache[key] = _solve_steady(setup, p, setup.op.x)
        x, F, F_c = cache[key]
        return x.copy(), F, F_c.copy()
    iv = setup.v_index
    q = p.copy()
    q[iv] = 0.0
    cache = _cache(setup, "_steady_table")
    key = q.tobytes()
    if key not in cache:
        lo, hi = (kmh_to_ms(v) for v in cfg.speed_range_kmh)
        grid = np.linspace(lo, hi, _N_SPEED_TABLE)
        start = int(np.argmin(np.abs(grid - p_nominal_speed(setup))))
        xs = np.empty((len(grid), setup.model.n_states))
        Fs = np.empty(len(grid))
        Fcs = np.empty((len(grid), len(setup.vib_names)))
        for order in (range(start, len(grid)), range(start - 1, -1, -1)):
            x = setup.op.x
            for k in order:
                q[iv] = grid[k]
                x, Fs[k], Fcs[k] = _solve_steady(setup, q, x)
                xs[k] = x
        # one table (state, F_B, per-magnet forces) for one interpolation per episode
        cache[key] = (grid.tolist(), np.column_stack([xs, Fs, Fcs]))
    grid_l, table = cache[key]
    row = interp_rows(float(p[iv]), grid_l, table)
    n_x = len(setup.op.x)
    return row[:n_x], float(row[n_x]), row[n_x + 1:]


def interp_rows(x: float, xp: Sequence[float], fp: np.ndarray) -> np.ndarray:
    """``numpy.interp(x, xp, fp[:, j])`` for every column j of ``fp`` at once (or of a
    1-D ``fp``), bit for bit: the same bracket, the same formula
    ``slope * (x - xp[j]) + fp[j]`` and the same exact-node and NaN rules.

    ``xp`` (increasing) as a list is the fastest (one ``bisect``)."""
    n = len(xp)
    if x != x:
        return np.full(fp.shape[1:], x)
    if x <= xp[0]:
        return fp[0].copy()
    if x >= xp[n - 1]:
        return fp[n - 1].copy()
    j = bisect.bisect_right(xp, x) - 1
    x_j, x_j1 = float(xp[j]), float(xp[j + 1])
    if x_j == x:
        return fp[j].copy()
    lo, hi = fp[j], fp[j + 1]
    slope = (hi - lo) / (x_j1 - x_j)
    out = slope * (x - x_j) + lo
    total = float(out.sum())
    if total != total:  # a NaN (or inf - inf): numpy's fallbacks, element by element
        bad = np.isnan(out)
        out = np.where(bad, slope * (x - x_j1) + hi, out)
        out = np.where(np.isnan(out) & (lo == hi), lo, out)
    return out


def p_nominal_speed(setup: PlantSetup) -> float:
    """Speed (m/s) of the nominal parameter vector."""
    return float(setup.p_nom[setup.v_index])


def _steady_grid(setup: PlantSetup, p: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Steady brake force on the speed grid (cached per setup and parameter vector: the
    discrete friction levels give a few distinct vectors)."""
    cache = _cache(setup, "_steady_grid")
    key = (p.tobytes(), grid.tobytes())
    if key not in cache:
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
    n_x = len(x_ss)
    if setup.nudge is not None:
        # frame: the steady state plus a random share of the asym2 mode nudge
        x0 = x_ss + setup.nudge * (cfg.init_noise / 0.05) * rng.uniform(-1.0, 1.0)
        mean0 = F_c_ss * (F_ref[0] / F_ss)
    elif cfg.start_on_limit_cycle and setup.lc_periodic and v_tab is None:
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
