"""Simple reference controllers: no control, and virtual-damper current feedback.

- :class:`NominalInput` (``none``): the open loop, every input held at its nominal value
  (the uncontrolled ``baseline`` of the evaluation).
- :class:`CurrentFeedback` (``virtual-damper``): static feedback of the measured coil
  current(s), u = u_op + R_v (i - i_op). With R_v > 0 this is a *negative virtual
  resistance*: the coil circuit behaves like a source with the smaller resistance
  R_el - R_v, the flux becomes stiffer against air-gap changes and the inertial coupling
  of mechanism (2) (inertial coupling, ch. 4) weakens, so the vibration is damped; the steady state
  is unchanged (i = i_op at rest). Default R_v = 0.9 R_loop. It needs no model beyond
  the nominal current. It cannot act on a mode whose loop current stays constant: the
  asymmetric mode of series-connected magnets (seed NOTES: the two magnets move
  oppositely, the loop current does not change), so on ``double-series`` it leaves the
  unstable asymmetric mode untouched.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from controllers.errors import DesignError
from controllers.linear_plant import LinearPlant, as_array, resolve_inputs
from controllers.lqr import closed_loop_eigenvalues, discretize

__all__ = ["CurrentFeedback", "NominalInput", "design_none", "design_virtual_damper"]


class NominalInput:
    """The open loop: all inputs at the operating-point value (controller ``none``)."""

    kind = "none"
    measurements: tuple[str, ...] = ()

    def __init__(self, u_op, input_names: Sequence[str], sample_time: float | None = 1e-3,
                 name: str = "none", design: Mapping[str, Any] | None = None) -> None:
        self.input_names = tuple(input_names)
        self.u_op = as_array(u_op, (len(self.input_names),), "u_op")
        self.sample_time = sample_time
        self.name = name
        self.design_info = dict(design or {})

    @classmethod
    def design(cls, plant: LinearPlant, **kw) -> NominalInput:
        """The open loop at ``plant``'s nominal input (see :func:`design_none`)."""
        return design_none(plant, **kw)

    def reset(self) -> None:
        """Nothing to reset."""

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """The nominal input."""
        return self.u_op.copy()

    def to_dict(self) -> dict[str, Any]:
        """Exact numeric content."""
        return {"kind": self.kind, "name": self.name, "u_op": self.u_op.tolist(),
                "input_names": list(self.input_names), "sample_time": self.sample_time}

    @classmethod
    def from_dict(cls, d, design=None):
        """Rebuild from :meth:`to_dict` output."""
        return cls(d["u_op"], d["input_names"], d["sample_time"], d["name"], design)


class CurrentFeedback:
    """Static output feedback u = u_op + G (y - y_op) on the controlled inputs.

    Parameters
    ----------
    G : array (n_c x n_y)
        Gains (V/A for current feedback).
    y_op : array (n_y,)
        Measured outputs at the operating point.
    u_op : array
        Operating-point input (all inputs).
    controlled : sequence of int
        Controlled input indices.
    measurements : sequence of str
        Measured outputs.
    input_names : sequence of str
        All input names.
    sample_time : float or None
        Sample time (s).
    """

    kind = "output_feedback"

    def __init__(self, G, y_op, u_op, controlled, measurements, input_names,
                 sample_time: float | None = 1e-3, name: str = "virtual-damper",
                 design: Mapping[str, Any] | None = None) -> None:
        self.measurements = tuple(measurements)
        self.input_names = tuple(input_names)
        self.controlled = tuple(int(i) for i in controlled)
        self.G = as_array(G, (len(self.controlled), len(self.measurements)), "G")
        self.y_op = as_array(y_op, (len(self.measurements),), "y_op")
        self.u_op = as_array(u_op, (len(self.input_names),), "u_op")
        self.sample_time = None if sample_time is None else float(sample_time)
        self.name = name
        self.design_info = dict(design or {})

    @classmethod
    def design(cls, plant: LinearPlant, **kw) -> CurrentFeedback:
        """Virtual-damper current feedback (see :func:`design_virtual_damper`)."""
        return design_virtual_damper(plant, **kw)

    def reset(self) -> None:
        """Static law: nothing to reset."""

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """Absolute input."""
        u = self.u_op.copy()
        u[list(self.controlled)] += self.G @ (np.asarray(y, dtype=float) - self.y_op)
        return u

    def to_dict(self) -> dict[str, Any]:
        """Exact numeric content."""
        return {"kind": self.kind, "name": self.name, "G": self.G.tolist(),
                "y_op": self.y_op.tolist(), "u_op": self.u_op.tolist(),
                "controlled": list(self.controlled), "measurements": list(self.measurements),
                "input_names": list(self.input_names), "sample_time": self.sample_time}

    @classmethod
    def from_dict(cls, d, design=None):
        """Rebuild from :meth:`to_dict` output."""
        return cls(d["G"], d["y_op"], d["u_op"], d["controlled"], d["measurements"],
                   d["input_names"], d["sample_time"], d["name"], design)


def design_none(plant: LinearPlant, sample_time: float | None = 1e-3) -> NominalInput:
    """The uncontrolled reference at ``plant``'s nominal input."""
    E = np.linalg.eigvals(np.asarray(plant.sys.A))
    return NominalInput(plant.op.u, plant.input_names, sample_time, "none", {
        "type": "none", "closed_loop_eigenvalues": E[np.argsort(-E.real)],
        "plant": plant.meta, "operating_point": plant.operating_point_dict(),
        "controlled_inputs": [], "units": plant.signal_units(),
    })


def design_virtual_damper(plant: LinearPlant, fraction: float = 0.9,
                          sample_time: float | None = 1e-3) -> CurrentFeedback:
    """Negative virtual resistance R_v = ``fraction`` R_loop on every loop current.

    The measured currents are the model outputs ``i`` / ``i_<loop>``; a loop of n coils
    has n R_el and n u_src (plant/electrical.py), so the gain on the source voltage is
    ``fraction`` R_el for every loop size. With several loops on one source the gain
    acts on the mean of the loops' currents.
    """
    if not 0.0 <= fraction < 1.0:
        raise DesignError(f"virtual-damper fraction {fraction!r} must be in [0, 1) "
                          "(1 cancels the coil resistance: no steady state)")
    inputs = resolve_inputs(plant, "voltage")
    currents = [n for n in plant.output_names if n == "i" or (n.startswith("i_")
                                                               and n[2:].isalpha())]
    if not currents:
        raise DesignError(f"model {plant.model.name!r} has no coil-current output")
    # A loop of n coils gets n u_src and has n R_el (plant/electrical.py), so R_v on the
    # source is fraction * R_el whatever n; several loops share it (mean current).
    G = np.array([[fraction * plant.params.R_el / len(currents)] * len(currents)])
    idx = [plant.input_names.index(n) for n in inputs]
    y_op = np.array([plant.op.outputs[n] for n in currents])
    out_idx = [plant.output_names.index(n) for n in currents]
    A = np.asarray(plant.sys.A)
    B = np.asarray(plant.sys.B)[:, idx]
    C = np.asarray(plant.sys.C)[out_idx]
    if sample_time:
        Ad, Bd = discretize(A, B, sample_time)
        E = closed_loop_eigenvalues(Ad, Bd, -G @ C, sample_time)
    else:
        E = closed_loop_eigenvalues(A, B, -G @ C)
    return CurrentFeedback(G, y_op, plant.op.u, idx, currents, plant.input_names, sample_time,
                           "virtual-damper", {
                               "type": "virtual-damper", "fraction": fraction,
                               "controlled_inputs": list(inputs),
                               "closed_loop_eigenvalues": E, "plant": plant.meta,
                               "operating_point": plant.operating_point_dict(),
                               "discrete": bool(sample_time),
                               "units": plant.signal_units(),
                           })
