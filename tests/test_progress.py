"""One progress protocol (plant/progress.py) for every long library call: maps, batched
linearisations, frame speed sweeps, Hopf branches (tests/test_hopf.py) report
``(done, total, label)``."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from plant.models import get_model
from plant.params import BrakeParams
from plant.progress import scaled


class Recorder:
    def __init__(self):
        self.calls: list[tuple[float, float, str]] = []

    def __call__(self, done: float, total: float, label: str = "") -> None:
        self.calls.append((done, total, label))

    def check(self, total: float) -> None:
        assert self.calls, "no progress reported"
        done = [c[0] for c in self.calls]
        assert all(b >= a for a, b in itertools.pairwise(done))  # never backwards
        assert done[-1] == pytest.approx(total) and all(c[1] == total for c in self.calls)
        assert all(isinstance(c[2], str) for c in self.calls)


def test_stability_map_reports_points():
    from plant.maps import stability_map

    p = BrakeParams()
    rec = Recorder()
    stability_map(get_model("single", p), p, ("C_rot", np.linspace(0.5, 3.0, 7)),
                  ("k_mu", np.linspace(-0.04, 0.0, 5)), progress=rec, chunk=10)
    rec.check(35)
    assert len(rec.calls) == 4  # one call per chunk of 10 points


def test_frame_speed_sweep_reports_speeds():
    from plant.frame.model import frame_model
    from plant.frame.sweeps import speed_sweep
    from plant.presets import preset
    from plant.units import kmh_to_ms

    p = preset("thesis-ch5-frame")
    rec = Recorder()
    outer = Recorder()
    speed_sweep(frame_model("original", p), p, kmh_to_ms(np.array([30.0, 20.0])),
                progress=rec)
    rec.check(2)
    assert [c[2] for c in rec.calls] == ["30 km/h", "20 km/h"]
    # a part of a larger job through plant.progress.scaled
    cb = scaled(outer, 4.0, 2.0, 10.0, "original")
    assert cb is not None
    cb(1.0, 2.0, "30 km/h")
    assert outer.calls == [(5.0, 10.0, "original: 30 km/h")]
