"""Shared cases of the frame tests: the thesis-ch5-frame parameters and the cached steady
states continued down a fixed speed ladder (one path, so every test sees the same branch
whatever order the tests run in)."""

from __future__ import annotations

from plant.frame.linear_modes import frame_modes, mode_by_label
from plant.frame.steady import frame_steady_state
from plant.presets import preset
from plant.units import kmh_to_ms

P = preset("thesis-ch5-frame")
KMH = kmh_to_ms(1.0)

_OPS: dict = {}
#: Speed ladder (km/h) of the continuation behind :func:`op_at`, as in a braking run.
_LADDER = (80, 72, 65, 60, 55, 50, 45, 40, 35, 30, 25, 20, 15, 12, 10, 8, 7, 6, 5, 4, 3, 2)


def op_at(models, design: str, v_kmh: float, **changes):
    """Cached steady state, continued down the fixed speed ladder from 80 km/h.

    The branch (contact pattern) can depend on the start (snap-through folds); a fixed
    path makes every test see the same state whatever order the tests run in.
    """
    key = (design, v_kmh, tuple(sorted(changes.items())))
    if key not in _OPS:
        above = [v for v in _LADDER if v > v_kmh]
        x0 = op_at(models, design, above[-1], **changes).x if above else None
        _OPS[key] = frame_steady_state(models[design], P.replace(v=v_kmh * KMH, **changes),
                                       x0=x0)
    return _OPS[key]


def re_of(models, design, v_kmh, label, **changes):
    op = op_at(models, design, v_kmh, **changes)
    m = mode_by_label(frame_modes(models[design], op), label)
    assert m is not None, f"no {label} mode for {design} at {v_kmh} km/h"
    return m
