"""Fixtures of the frame tests: the frame models of every design, built once per session
(casadi build + compile ~1 s each)."""

from __future__ import annotations

import pytest

from plant.frame.model import frame_model
from tests.frame._frame_cases import P


@pytest.fixture(scope="session")
def models():
    return {d: frame_model(d, P) for d in ("original", "d1", "d2", "d3", "parallel")}
