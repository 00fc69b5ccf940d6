"""Matplotlib figures of the stability analysis (Agg backend, atomic PNG writes).

Used by the CLI (``--plot``), the demo report and the experiments scripts, so a figure is
drawn in one place only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from plant.atomic_io import atomic_savefig

__all__ = [
    "plot_border",
    "plot_curves",
    "plot_map",
    "plot_rootlocus",
    "plot_roots",
    "save",
]

_COLORS = {"real": "k", "symmetric": "tab:blue", "asymmetric": "tab:red",
           "oscillatory": "tab:blue"}


def save(fig, path: str | Path) -> Path:
    """Write ``fig`` atomically to ``path`` and close it."""
    out = atomic_savefig(fig, path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_roots(eigs: Sequence[dict], title: str, path: str | Path) -> Path:
    """Roots in the complex plane (Fig. 4.1); ``eigs`` are eigenvalue dicts."""
    fig, ax = plt.subplots(figsize=(5, 4))
    for e in eigs:
        c = _COLORS.get(e["label"], "tab:green")
        ax.plot(e["re"], e["im"], "x", color=c, ms=9, mew=2)
    for lab in sorted({e["label"] for e in eigs}):
        ax.plot([], [], "x", color=_COLORS.get(lab, "tab:green"), label=lab)
    ax.axvline(0, color="0.5", lw=0.8)
    ax.axhline(0, color="0.5", lw=0.8)
    ax.set_xlabel("Re λ (1/s)")
    ax.set_ylabel("Im λ (1/s)")
    ax.set_title(title)
    ax.legend()
    ax.grid(alpha=0.3)
    return save(fig, path)


def plot_curves(
    x: np.ndarray,
    curves: Mapping[str, np.ndarray],
    xlabel: str,
    path: str | Path,
    title: str = "",
    marks: Mapping[str, float] | None = None,
    ncols: int = 3,
) -> Path:
    """One small panel per curve against ``x`` (Figs. 4.2/4.3), optional vertical marks."""
    n = len(curves)
    nrows = int(np.ceil(n / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(4 * ncols, 2.8 * nrows), squeeze=False)
    for ax, (name, y) in zip(axes.flat, curves.items()):
        ax.plot(x, y)
        ax.axhline(0, color="0.5", lw=0.8)
        for lab, v in (marks or {}).items():
            ax.axvline(v, ls="--", color="tab:red", lw=0.8, label=lab)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel(xlabel)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[n:]:
        ax.axis("off")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return save(fig, path)


def plot_map(smap, path: str | Path, title: str = "", xlabel: str | None = None,
             ylabel: str | None = None, extra: Sequence[tuple] = (),
             markers: Sequence[tuple] = ()) -> Path:
    """Stability map: green stable, red unstable, black border (Fig. 4.4).

    ``extra``: (x, y, label[, style dict]) curves to overlay (e.g. the friction fit (2.3));
    ``markers``: (x, y, label) points.
    """
    from matplotlib.colors import ListedColormap

    fig, ax = plt.subplots(figsize=(5, 4))
    Z = np.where(smap.ok, smap.stable.astype(float), np.nan)
    ax.pcolormesh(smap.x, smap.y, Z, cmap=ListedColormap(["#f4a3a3", "#a8dba8"]),
                  vmin=0, vmax=1, shading="nearest")
    if np.nanmin(smap.max_re) < 0 < np.nanmax(smap.max_re):
        ax.contour(smap.x, smap.y, smap.max_re, levels=[0.0], colors="k", linewidths=1.2)
    for item in extra:
        xs, ys, lab = item[:3]
        style = item[3] if len(item) > 3 else {"ls": "--", "color": "tab:blue"}
        ax.plot(xs, ys, label=lab, **style)
    for xm, ym, lab in markers:
        ax.plot(xm, ym, "o", color="tab:blue", ms=7, label=lab)
    if extra or markers:
        ax.legend(fontsize=8)
    ax.set_xlim(smap.x[0], smap.x[-1])
    ax.set_ylim(smap.y[0], smap.y[-1])
    ax.set_xlabel(xlabel or smap.x_name)
    ax.set_ylabel(ylabel or smap.y_name)
    ax.set_title(title or f"stability map {smap.y_name} vs {smap.x_name}")
    return save(fig, path)


def plot_rootlocus(locus, path: str | Path, title: str = "", real_parts: bool = True) -> Path:
    """Root locus (left) and real parts of the oscillatory tracks (right), Fig. 4.14."""
    ncols = 2 if real_parts else 1
    fig, axes = plt.subplots(1, ncols, figsize=(5 * ncols, 4), squeeze=False)
    ax = axes[0, 0]
    seen = set()
    for j in range(locus.tracks.shape[1]):
        pat = locus.patterns[0, j]
        lab = locus.labels[len(locus.values) // 2, j]
        c = _COLORS.get(lab if lab == "real" else pat, "tab:green")
        name = None if lab in seen else lab
        seen.add(lab)
        ax.plot(locus.tracks[:, j].real, locus.tracks[:, j].imag, "-", color=c, label=name)
        ax.plot(locus.tracks[0, j].real, locus.tracks[0, j].imag, "o", color=c, ms=3)
    ax.axvline(0, color="0.5", lw=0.8)
    ax.set_xlabel("Re λ (1/s)")
    ax.set_ylabel("Im λ (1/s)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title(title or f"root locus over {locus.param} (o: start)")
    if real_parts:
        ax = axes[0, 1]
        for j in range(locus.tracks.shape[1]):
            if np.all(locus.labels[:, j] == "real") or locus.tracks[len(locus.values) // 2,
                                                                     j].imag < 0:
                continue
            pat = locus.patterns[0, j]
            ax.plot(locus.values, locus.tracks[:, j].real, color=_COLORS.get(pat, "tab:green"),
                    label=pat)
        ax.axhline(0, color="0.5", lw=0.8)
        ax.set_xlabel(locus.param)
        ax.set_ylabel("Re λ (1/s)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        ax.set_title("real parts of the oscillatory pairs")
    fig.tight_layout()
    return save(fig, path)


def plot_border(border, path: str | Path, title: str = "") -> Path:
    """A criterion along one parameter with its zero crossings marked."""
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(border.scan, border.values)
    ax.axhline(0, color="0.5", lw=0.8)
    for c in border.crossings:
        ax.axvline(c, ls="--", color="tab:red")
        ax.annotate(f"{c:.4g}", (c, 0), textcoords="offset points", xytext=(4, 6),
                    fontsize=8)
    ax.set_xlabel(border.param)
    ax.set_ylabel(f"{border.criterion} (> 0 stable)")
    ax.set_title(title or f"{border.criterion} along {border.param}")
    ax.grid(alpha=0.3)
    return save(fig, path)
