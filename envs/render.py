"""Rendering of the track-brake environments: a matplotlib (Agg) plot of recent signals."""

from __future__ import annotations

import numpy as np

__all__ = ["render_history"]


def render_history(history: dict, setup, fig=None, mode: str = "rgb_array"):
    """Draw brake force, its running mean and the actuator command of the last 0.5 s.

    Returns
    -------
    image : numpy.ndarray or None
        ``(H, W, 3)`` uint8 for ``rgb_array``, None for ``human`` (the figure is drawn
        and, with an interactive backend, shown).
    fig : matplotlib.figure.Figure
        The figure, reused on the next call.
    """
    import matplotlib

    if mode == "rgb_array":
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        if fig is None:
            fig = Figure(figsize=(6.4, 4.0), dpi=80)
            FigureCanvasAgg(fig)
    else:
        import matplotlib.pyplot as plt

        if fig is None:
            fig = plt.figure(figsize=(6.4, 4.0), dpi=80)
    fig.clf()
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    t = np.asarray(history.get("t", ()))
    unit_cmd = "V" if setup.config.actuator == "voltage" else "bar"
    scale_cmd = 1.0 if unit_cmd == "V" else 1e-5
    if len(t):
        ax1.plot(t, np.asarray(history["F_B"]) / 1e3, label="F_B")
        ax1.plot(t, np.asarray(history["F_B_mean"]) / 1e3, label="mean F_B")
        ax2.plot(t, np.asarray(history["cmd"]) * scale_cmd, color="C2")
        ax1.legend(loc="upper right", fontsize=8)
    ax1.set_ylabel("brake force (kN)")
    ax2.set_ylabel(f"command ({unit_cmd})")
    ax2.set_xlabel("time (s)")
    fig.suptitle(f"{setup.config.model} / {setup.config.actuator}", fontsize=9)
    fig.canvas.draw()
    if mode == "rgb_array":
        img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
        return img, fig
    if matplotlib.get_backend().lower() != "agg":
        import matplotlib.pyplot as plt

        plt.pause(0.001)
    return None, fig
