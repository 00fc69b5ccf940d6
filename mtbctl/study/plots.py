"""Reusable report plots (matplotlib, Agg): stability maps, sweeps, bars, Pareto fronts.

Every function takes plain arrays and returns a ``matplotlib.figure.Figure``; the caller
embeds it with :meth:`mtbctl.study.document.ReportDocument.figure`. Units in the labels
are the caller's (km/h at the edges, SI otherwise).
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import TwoSlopeNorm
from matplotlib.figure import Figure

__all__ = ["fig_to_png", "pareto_front", "plot_bars", "plot_pareto", "plot_root_loci",
           "plot_stability_maps", "plot_sweep", "plot_time_histories"]


def fig_to_png(fig: Figure, dpi: int = 110) -> bytes:
    """Render ``fig`` to PNG bytes and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def plot_stability_maps(
    x: np.ndarray, y: np.ndarray, maps: Mapping[str, np.ndarray], xlabel: str, ylabel: str,
    zlabel: str = "max Re(λ) (1/s)",
) -> Figure:
    """One panel per group: colour = ``z`` on the (x, y) grid, black line at z = 0.

    Parameters
    ----------
    x, y : numpy.ndarray
        Grid values (1-D, length nx and ny).
    maps : mapping of str to numpy.ndarray
        Group label -> z of shape (ny, nx); NaN for points without a result (hatched).
    xlabel, ylabel, zlabel : str
        Axis labels with units.
    """
    n = len(maps)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.6 * rows), squeeze=False,
                             constrained_layout=True)
    finite = np.concatenate([z[np.isfinite(z)].ravel() for z in maps.values()] or [[0.0]])
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (-1.0, 1.0)
    lo, hi = min(lo, -1e-9), max(hi, 1e-9)
    norm = TwoSlopeNorm(vcenter=0.0, vmin=lo, vmax=hi)
    mesh = None
    for ax, (label, z) in zip(axes.flat, maps.items()):
        ax.set_facecolor("0.85")
        mesh = ax.pcolormesh(x, y, np.ma.masked_invalid(z), cmap="RdBu_r", norm=norm,
                             shading="nearest")
        if len(x) > 1 and len(y) > 1 and np.nanmin(z) < 0 < np.nanmax(z):
            ax.contour(x, y, z, levels=[0.0], colors="k", linewidths=1.2)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    if mesh is not None:
        fig.colorbar(mesh, ax=axes, label=zlabel + " (black: = 0)", shrink=0.9)
    return fig


def plot_sweep(x: np.ndarray, series: Mapping[str, np.ndarray], xlabel: str,
               ylabel: str, zero_line: bool = True) -> Figure:
    """Lines of a result over one axis, one per series.

    Labels of the form ``"group, detail"`` share a colour per group and get a line
    style per detail, so that many lines stay readable.
    """
    fig, ax = plt.subplots(figsize=(7.0, 4.2), constrained_layout=True)
    groups = list(dict.fromkeys(k.split(", ")[0] for k in series))
    colours = plt.get_cmap("tab10" if len(groups) <= 10 else "tab20")
    styles = ["-", "--", ":", "-."]
    seen: dict[str, int] = {}
    for label, y in series.items():
        g = label.split(", ")[0]
        k = seen.get(g, 0)
        seen[g] = k + 1
        ax.plot(x, y, color=colours(groups.index(g) % colours.N), ls=styles[k % 4],
                marker="o" if k < 4 else "x", ms=2.5, lw=1.2, label=label)
    if zero_line:
        ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2 if len(series) > 8 else 1)
    return fig


def plot_root_loci(panels: Mapping[str, tuple[np.ndarray, list, list]], xlabel: str,
                   freq_min_hz: float = 0.0) -> Figure:
    """Root loci: eigenvalues (Re in 1/s, frequency in Hz) coloured by a swept parameter.

    Parameters
    ----------
    panels : mapping of str to (x, re, freq)
        Group label -> swept values (n,), and per value the lists of eigenvalue real
        parts and frequencies (one entry per conjugate pair).
    xlabel : str
        Label of the swept parameter (colour bar).
    freq_min_hz : float
        Modes at or below this frequency are left out (real flux modes at 0 Hz).
    """
    n = len(panels)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.6 * rows), squeeze=False,
                             constrained_layout=True)
    xs_all = np.concatenate([np.asarray(p[0], float) for p in panels.values()]
                            or [np.zeros(1)])
    norm = plt.Normalize(float(np.nanmin(xs_all)), float(np.nanmax(xs_all)))
    sc = None
    for ax, (label, (x, re, freq)) in zip(axes.flat, panels.items()):
        pts = [(xv, r, f) for xv, rr, ff in zip(x, re, freq) for r, f in zip(rr, ff)
               if f > freq_min_hz]
        if pts:
            xv, r, f = (np.asarray(v, float) for v in zip(*pts))
            sc = ax.scatter(r, f, c=xv, cmap="viridis", norm=norm, s=12)
        ax.axvline(0.0, color="k", lw=0.8)
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("Re(λ) (1/s)")
        ax.set_ylabel("Im(λ)/2π (Hz)")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    if sc is not None:
        fig.colorbar(sc, ax=axes, label=xlabel, shrink=0.9)
    return fig


def plot_time_histories(curves: Mapping[str, tuple[np.ndarray, np.ndarray]], xlabel: str,
                        ylabel: str) -> Figure:
    """One panel per curve (label -> (t, y)), stacked, shared time axis."""
    n = max(len(curves), 1)
    fig, axes = plt.subplots(n, 1, figsize=(7.0, 1.9 * n + 0.6), sharex=True, squeeze=False,
                             constrained_layout=True)
    for ax, (label, (t, y)) in zip(axes[:, 0], curves.items()):
        ax.plot(t, y, lw=0.7)
        ax.set_title(label, fontsize=8, loc="left")
        ax.set_ylabel(ylabel, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel(xlabel)
    return fig


def plot_bars(labels: Sequence[str], mean: Sequence[float], low: Sequence[float],
              high: Sequence[float], ylabel: str) -> Figure:
    """Bar per group at the mean, whiskers from min to max."""
    m, lo, hi = (np.asarray(v, dtype=float) for v in (mean, low, high))
    fig, ax = plt.subplots(figsize=(max(4.0, 0.9 * len(labels) + 2), 3.6),
                           constrained_layout=True)
    pos = np.arange(len(labels))
    ax.bar(pos, m, color="tab:blue", alpha=0.75)
    ax.errorbar(pos, m, yerr=[m - lo, hi - m], fmt="none", ecolor="k", capsize=4)
    ax.set_xticks(pos, labels, rotation=20, ha="right", fontsize=8)
    ax.set_ylabel(ylabel + " (bar: mean, whiskers: min-max)")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.grid(axis="y", alpha=0.3)
    return fig


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the points not dominated when maximising ``x`` and minimising ``y``."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
    order = ok[np.lexsort((y[ok], -x[ok]))]        # x descending, then y ascending
    front, best = [], np.inf
    for i in order:
        if y[i] < best:
            front.append(i)
            best = y[i]
    return np.asarray(front, dtype=int)


def plot_pareto(groups: Mapping[str, tuple[np.ndarray, np.ndarray]], xlabel: str,
                ylabel: str) -> Figure:
    """Scatter per group and the overall Pareto front (large x, small y is better)."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
    xs, ys = [], []
    for label, (x, y) in groups.items():
        ax.scatter(x, y, s=14, alpha=0.7, label=label)
        xs.append(np.asarray(x, float))
        ys.append(np.asarray(y, float))
    if xs:
        x_all, y_all = np.concatenate(xs), np.concatenate(ys)
        idx = pareto_front(x_all, y_all)
        if idx.size:
            ax.plot(x_all[idx], y_all[idx], "k--", lw=1.0, label="Pareto front")
    ax.set_xlabel(xlabel + "  (larger is better)")
    ax.set_ylabel(ylabel + "  (smaller is better)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig
