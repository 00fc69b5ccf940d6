"""Deterministic evaluation of a policy on fixed scenario seeds."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np

__all__ = ["EvalResult", "evaluate_policy"]


class EvalResult(NamedTuple):
    """Evaluation over fixed seeds (means over episodes).

    Attributes
    ----------
    mean_return, std_return : float
        Episode return (-).
    r_vib, r_def, r_u : float
        Mean per-episode sums of the reward terms (-).
    F_B_mean : float
        Mean brake force over the second half of the episodes (N).
    F_B_ref : float
        Mean steady brake force reference (N).
    F_B_osc_rms : float
        RMS of F_B - running mean over the second half (N).
    returns : tuple of float
        Return of each episode.
    """

    mean_return: float
    std_return: float
    r_vib: float
    r_def: float
    r_u: float
    F_B_mean: float
    F_B_ref: float
    F_B_osc_rms: float
    returns: tuple[float, ...]

    def as_dict(self) -> dict:
        """JSON-ready dict."""
        d = self._asdict()
        d["returns"] = list(self.returns)
        return d


def evaluate_policy(policy: Callable[[np.ndarray], np.ndarray], env_id: str,
                    seeds: Sequence[int], env_kwargs: dict | None = None) -> EvalResult:
    """Run one episode per seed with ``policy(obs) -> action`` (deterministic).

    Parameters
    ----------
    policy : callable
        Observation -> normalised action (e.g. :meth:`ExportedPolicy.forward`).
    env_id : str
        Registered id (``mtb/SingleVoltage-v0``).
    seeds : sequence of int
        Scenario seeds (episode parameters and start phase).
    env_kwargs : dict, optional
        Extra env arguments.
    """
    env = gym.make(env_id, **(env_kwargs or {}))
    rets, vib, dfc, eff, fbm, fref, osc = [], [], [], [], [], [], []
    for seed in seeds:
        obs, info = env.reset(seed=int(seed))
        total = rv = rd = ru = 0.0
        F: Any = []  # a list while running, then an array
        M: Any = []
        done = False
        while not done:
            obs, r, term, trunc, info = env.step(np.asarray(policy(obs), np.float32))
            total += float(r)
            rv += info["r_vib"]
            rd += info["r_def"]
            ru += info["r_u"]
            F.append(info["F_B"])
            M.append(info["F_B_mean"])
            done = term or trunc
        F, M = np.asarray(F), np.asarray(M)
        h = slice(len(F) // 2, None)
        rets.append(total)
        vib.append(rv)
        dfc.append(rd)
        eff.append(ru)
        fbm.append(float(F[h].mean()))
        fref.append(float(info["F_B_ref"]))
        osc.append(float(np.sqrt(np.mean((F[h] - M[h]) ** 2))))
    env.close()
    return EvalResult(float(np.mean(rets)), float(np.std(rets)), float(np.mean(vib)),
                      float(np.mean(dfc)), float(np.mean(eff)), float(np.mean(fbm)),
                      float(np.mean(fref)), float(np.sqrt(np.mean(np.square(osc)))),
                      tuple(float(r) for r in rets))
