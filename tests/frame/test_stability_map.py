"""The vectorised stability map of the four-magnet frame (plant/frame/stability_map.py)
against the point-wise analysis."""

from __future__ import annotations

import pytest

from plant.frame.stability_map import stability_map
from tests.frame._frame_cases import KMH, P, op_at, re_of


def test_map_equals_pointwise_analysis(models):
    op = op_at(models, "original", 20)
    # the vectorised map (Function.map + batched Newton) agrees with point-wise analysis
    r = stability_map(models["original"], P, [25 * KMH, 20 * KMH], [0.47e-3, 0.5e-3])
    assert r["converged"].all()
    a2 = re_of(models, "original", 20, "asym2")
    assert r["re_asym2"][1, 0] == pytest.approx(a2.re, rel=1e-6, abs=1e-6)
    assert r["F_B"][1, 0] == pytest.approx(op.outputs["F_B"], rel=1e-8)
