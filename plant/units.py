"""Unit conversions used at the edges (CLI, plots, presets that quote the thesis).

Everything inside the plant is SI; km/h and bar appear only through these helpers.
"""

from __future__ import annotations

__all__ = ["BAR", "KMH", "bar_to_pa", "kmh_to_ms", "ms_to_kmh", "pa_to_bar"]

KMH = 1.0 / 3.6
"""One km/h in m/s."""

BAR = 1.0e5
"""One bar in Pa."""


def kmh_to_ms(v_kmh):
    """Convert a speed from km/h to m/s (works on floats, arrays and casadi symbols)."""
    return v_kmh / 3.6


def ms_to_kmh(v_ms):
    """Convert a speed from m/s to km/h (works on floats, arrays and casadi symbols)."""
    return v_ms * 3.6


def bar_to_pa(p_bar):
    """Convert a pressure from bar to Pa."""
    return p_bar * BAR


def pa_to_bar(p_pa):
    """Convert a pressure from Pa to bar."""
    return p_pa / BAR
