"""The controller protocol: how a closed loop reaches the plant without importing
``controllers`` (README: dependency rule).

A controller is any object with

- ``measurements``: names of the model outputs (or states) it reads, in order;
- ``sample_time``: its sample time in s, or ``None`` for a continuous static law that
  may be evaluated at any instant (the simulator then calls it inside the right-hand
  side);
- ``reset()``: return to its initial internal state;
- ``__call__(t, y) -> u``: the absolute input vector (SI units, the model's
  ``input_names``) for time ``t`` (s) and measurement vector ``y``.

A plain callable ``f(t, y) -> u`` with attributes ``measurements`` and ``sample_time``
also qualifies. The simulator holds a sampled controller's output constant between
samples (zero-order hold).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["ConstantInput", "Controller"]


@runtime_checkable
class Controller(Protocol):
    """Maps measured outputs to plant inputs."""

    measurements: tuple[str, ...]
    sample_time: float | None

    def reset(self) -> None:
        """Return to the initial internal state."""

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """Input vector for time ``t`` (s) and measurements ``y``."""


class ConstantInput:
    """The open loop: a constant input vector (e.g. the nominal source voltage).

    Parameters
    ----------
    u : array_like
        Input values (SI units).
    """

    measurements: tuple[str, ...] = ()
    sample_time: float | None = None

    def __init__(self, u) -> None:
        self.u = np.atleast_1d(np.asarray(u, dtype=float))

    def reset(self) -> None:
        """Nothing to reset."""

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """Return the constant input."""
        return self.u
