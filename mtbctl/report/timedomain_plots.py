"""Matplotlib figures of the time-domain analyses (Agg backend, atomic PNG writes).

One place for each figure, used by the CLI (``--plot``), the demo report section
(:mod:`mtbctl.report.timedomain_analysis`) and ``experiments/ch4_timedomain``:

- :func:`plot_time_history` (Fig. 4.5/4.6), :func:`plot_phase_portrait` (Fig. 4.7),
- :func:`plot_energy_bars` (Figs. 4.10-4.13), :func:`plot_bifurcation` (beyond the
  thesis), :func:`plot_braking` (speed, F_B, RMS and PSD over 1 km/h windows, the
  analogue of Figs. 2.7-2.9).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from plant.atomic_io import atomic_savefig
from plant.energy import BALANCES, EnergyBalance
from plant.hopf import HopfResult
from plant.limit_cycle import LimitCycle
from plant.scenarios import BrakingResult
from plant.simulate import SimResult
from plant.units import ms_to_kmh

__all__ = [
    "plot_bifurcation",
    "plot_braking",
    "plot_energy_bars",
    "plot_phase_portrait",
    "plot_time_history",
    "save",
]


def save(fig, path: str | Path) -> Path:
    """Write ``fig`` atomically to ``path`` and close it."""
    out = atomic_savefig(fig, path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_time_history(res: SimResult, path: str | Path, names: Sequence[str] | None = None,
                      t_window: tuple[float, float] | None = None,
                      title: str | None = None) -> Path:
    """Stacked time histories (Fig. 4.5: alpha, omega, phi, F_R, F_A,y, F_B, i)."""
    if names is None:
        base = ["alpha", "omega", "phi", "F_R", "F_Ay", "F_B", "i"]
        names = [n for n in base if n in res.columns] or list(res.state_names)
    r = res if t_window is None else res.window(*t_window)
    fig, axes = plt.subplots(len(names), 1, figsize=(8, 1.5 * len(names)), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, n in zip(axes, names):
        ax.plot(r.t, r[n], lw=0.7)
        ax.set_ylabel(f"{n}\n[{r.units.get(n, '')}]")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t (s)")
    axes[0].set_title(title or f"{res.model_name}: time integration")
    return save(fig, path)


def plot_phase_portrait(lc: LimitCycle, path: str | Path, res: SimResult | None = None,
                        names: tuple[str, str, str] | None = None) -> Path:
    """Projections of the phase trajectory and the converged cycle (Fig. 4.7)."""
    a, w, p = names or tuple(lc.state_names[:3])
    fig = plt.figure(figsize=(11, 3.4))
    pairs = [(w, p), (a, p), (a, w)]
    for k, (n1, n2) in enumerate(pairs):
        ax = fig.add_subplot(1, 4, k + 1)
        if res is not None:
            ax.plot(res[n1], res[n2], lw=0.3, color="0.6", label="from rest")
        ax.plot(lc[n1], lc[n2], lw=1.5, color="tab:red", label="limit cycle")
        ax.set_xlabel(n1)
        ax.set_ylabel(n2)
        ax.grid(alpha=0.3)
        if k == 0:
            ax.legend(fontsize=7)
    ax = fig.add_subplot(1, 4, 4, projection="3d")
    if res is not None:
        ax.plot(res[a], res[w], res[p], lw=0.3, color="0.6")
    ax.plot(lc[a], lc[w], lc[p], lw=1.5, color="tab:red")
    ax.set_xlabel(a)
    ax.set_ylabel(w)
    ax.set_zlabel(p)
    fig.suptitle(f"{lc.model_name}: limit cycle {lc.frequency:.2f} Hz")
    fig.tight_layout()
    return save(fig, path)


def plot_energy_bars(eb: EnergyBalance, path: str | Path) -> Path:
    """Energy per period of each balance (Figs. 4.10-4.13); positive = into it."""
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.6))
    for ax, (name, terms) in zip(axes, BALANCES.items()):
        labels = list(terms)
        vals = [terms[n] * eb.terms[n] for n in labels]
        colors = ["tab:green" if v > 0 else "tab:red" for v in vals]
        ax.bar(range(len(vals)), vals, color=colors)
        ax.set_xticks(range(len(vals)))
        ax.set_xticklabels([("−" if terms[n] < 0 else "") + n[2:] for n in labels],
                           rotation=45, ha="right", fontsize=8)
        ax.axhline(0, color="k", lw=0.6)
        ax.set_title(f"{name}\nresidual {eb.balances[name]:.2e} J", fontsize=9)
        ax.set_ylabel("J per period")
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle(f"{eb.model_name}: energy balance over one period "
                 f"({eb.period * 1e3:.2f} ms)")
    fig.tight_layout()
    return save(fig, path)


def plot_bifurcation(hr: HopfResult, path: str | Path) -> Path:
    """Critical real part along the parameter and the periodic branch (amplitude)."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax1.plot(hr.values, hr.real_parts, "k.-", lw=0.8)
    ax1.axhline(0, color="0.5", lw=0.8)
    ax1.set_ylabel("max Re λ of pair (1/s)")
    ax1.grid(alpha=0.3)
    for pt in hr.points:
        for ax in (ax1, ax2):
            ax.axvline(pt.value, color="tab:purple", ls="--", lw=0.8)
        ax1.annotate(f"Hopf {pt.value:.4g}\n{pt.type}", (pt.value, 0), fontsize=8)
    if hr.branch:
        v = np.array([b.parameter for b in hr.branch])
        amp = np.array([b.amplitude for b in hr.branch])
        st = np.array([b.stable for b in hr.branch])
        if hr.points:
            v = np.r_[hr.points[0].value, v]
            amp = np.r_[0.0, amp]
            st = np.r_[st[0], st]
        ax2.plot(v, amp, "-", color="0.6", lw=0.8)
        ax2.plot(v[st], amp[st], "o", color="tab:blue", label="stable cycle")
        ax2.plot(v[~st], amp[~st], "o", mfc="none", color="tab:red", label="unstable cycle")
    stable_eq = np.where(hr.real_parts < 0, 0.0, np.nan)
    unstable_eq = np.where(hr.real_parts >= 0, 0.0, np.nan)
    ax2.plot(hr.values, stable_eq, "k-", lw=2, label="stable steady state")
    ax2.plot(hr.values, unstable_eq, "k--", lw=1, label="unstable steady state")
    ax2.set_xlabel(hr.param)
    ax2.set_ylabel(f"amplitude of {hr.amplitude_of}")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    ax1.set_title(f"{hr.model_name}: bifurcation diagram along {hr.param}")
    return save(fig, path)


def plot_braking(br: BrakingResult, path: str | Path, signal: str = "F_B") -> Path:
    """Braking manoeuvre: speed, brake force, RMS and PSD over speed windows."""
    r = br.sim
    w = br.windows
    fig, axes = plt.subplots(2, 2, figsize=(12, 7))
    ax = axes[0, 0]
    ax.plot(r.t, ms_to_kmh(r.params["v"]), "k")
    ax.set_ylabel("v (km/h)")
    ax.set_xlabel("t (s)")
    ax2 = ax.twinx()
    ax2.plot(r.t, r.u[:, 0], color="tab:orange", lw=0.8)
    ax2.set_ylabel("u_src (V)", color="tab:orange")
    ax.grid(alpha=0.3)
    ax = axes[0, 1]
    ax.plot(r.t, r[signal], lw=0.4)
    ax.set_ylabel(f"{signal} (N)")
    ax.set_xlabel("t (s)")
    ax.set_title(f"F_B,eq = {br.metrics['F_B_eq']:.0f} N")
    ax.grid(alpha=0.3)
    ax = axes[1, 0]
    if w["rms"].size:
        ax.semilogy(w["v_kmh"], np.maximum(w["rms"], 1e-6), "o-", ms=3)
    ax.set_xlabel("v (km/h), 1 km/h windows")
    ax.set_ylabel(f"RMS of {signal} vibration (N)")
    ax.invert_xaxis()
    ax.grid(alpha=0.3, which="both")
    ax = axes[1, 1]
    if w["rms"].size:
        psd = np.log10(np.maximum(np.asarray(w["psd"]), 1e-12))
        ax.pcolormesh(w["v_kmh"], w["freq_hz"], psd.T, shading="nearest", cmap="viridis")
        ax.invert_xaxis()
    ax.set_xlabel("v (km/h)")
    ax.set_ylabel("f (Hz)")
    ax.set_ylim(0, 100)
    ax.set_title(f"log10 PSD of {signal} (N²/Hz)")
    fig.suptitle(f"{r.model_name}: braking from {ms_to_kmh(r.params['v'][0]):.0f} km/h, "
                 f"mu {br.scenario.mu_level}")
    fig.tight_layout()
    return save(fig, path)
