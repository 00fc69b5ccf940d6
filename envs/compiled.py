"""The environment's integrator: one control period of the symbolic plant, compiled once.

:func:`compiled_step` turns a :class:`~plant.symbolic.SymbolicModel` into a function

    (x, u, p) -> (x_next, y)

that advances the state by one control period ``dt`` with ``n_sub`` fixed RK4 substeps
(inputs and parameters held constant over the period, zero-order hold) and returns the
selected outputs at the new state. It is built from the *same* casadi expressions that
linearisation and simulation use (README), once per configuration (module-level
cache), never per environment instance.

Evaluation avoids casadi's per-call ``DM`` conversions: the casadi function (for N
plants in a C loop over the rows) is generated as C and compiled by :mod:`plant.compiled` (the
suite's one compile cache, keyed by a hash of the source) and called through ``ctypes``
on numpy buffers, ~1 µs per call. Without a C compiler (or with ``MTBCTL_COMPILE=0``,
the one switch of every compiled path) the plain casadi function is used instead: same
numbers, ~30 µs per call.

Stiffness (measured on ``single``/``thesis-ch4``): the eigenvalues at the operating point
are -45 s⁻¹ (flux/eddy-current time constant ≈ 22 ms) and 1.3 ± 165i s⁻¹ (26 Hz mode), so
explicit RK4 with h = 1 ms has |λ h| ≤ 0.17, far inside its stability region; no
implicit method is needed.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from plant import compiled
from plant.symbolic import SymbolicModel

__all__ = ["CompiledStep", "cache_dir", "clear_cache", "compiled_step"]


def cache_dir() -> Path:
    """Directory of the compiled shared libraries (:func:`plant.compiled.cache_dir`)."""
    return compiled.cache_dir()


def _rk4_step(model: SymbolicModel, dt: float, n_sub: int) -> ca.Function:
    """Casadi function (x, u, p) -> x after ``n_sub`` RK4 steps of ``dt / n_sub``."""
    x, u, p = model.x, model.u, model.p
    f = model.f
    h = dt / n_sub
    xk = x
    for _ in range(n_sub):
        k1 = f(xk, u, p)
        k2 = f(xk + 0.5 * h * k1, u, p)
        k3 = f(xk + 0.5 * h * k2, u, p)
        k4 = f(xk + h * k3, u, p)
        xk = xk + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return ca.Function("rk4", [x, u, p], [xk])


class CompiledStep:
    """One control period of a model, callable on numpy buffers.

    Parameters
    ----------
    model : SymbolicModel
        The plant.
    dt : float
        Control period (s).
    n_sub : int
        RK4 substeps per control period.
    outputs : sequence of str
        Names of the outputs (``model.outputs``) or states returned at the new state.
    use_cc : bool, optional
        Compile to C and call through ctypes (default: :func:`plant.compiled.enabled`,
        a compiler is found and ``MTBCTL_COMPILE`` is not ``0``).

    Attributes
    ----------
    backend : {"cc", "casadi"}
        The evaluation path in use.
    n_x, n_u, n_p, n_y : int
        Sizes of state, input, parameter and output vectors.
    """

    def __init__(self, model: SymbolicModel, dt: float, n_sub: int,
                 outputs: Sequence[str], use_cc: bool | None = None) -> None:
        self.model = model
        self.dt = float(dt)
        self.n_sub = int(n_sub)
        self.output_names = tuple(outputs)
        x, u, p = model.x, model.u, model.p
        x_next = _rk4_step(model, dt, n_sub)(x, u, p)
        exprs = []
        for name in self.output_names:
            if name in model.outputs:
                exprs.append(ca.substitute(model.outputs[name], x, x_next))
            elif name in model.state_names:
                exprs.append(x_next[model.state_names.index(name)])
            else:
                raise KeyError(
                    f"{name!r} is neither an output nor a state of model {model.name!r}"
                )
        self.fn = ca.Function(
            "mtb_step", [x, u, p], [x_next, ca.vertcat(*exprs)], ["x", "u", "p"], ["xn", "y"]
        ).expand()
        self.n_x, self.n_u, self.n_p = model.n_states, model.n_inputs, int(p.numel())
        self.n_y = len(self.output_names)
        self._maps: dict[int, ca.Function] = {}
        self._lib: compiled.Library | None = None
        self._raw: compiled.RawFunction | None = None
        if use_cc is None:
            use_cc = compiled.enabled()
        self.backend = "casadi"
        if use_cc:
            self._compile()
            if self._lib is not None:
                self.backend = "cc"

    # --- batched functions ------------------------------------------------------------
    def mapped(self, n: int) -> ca.Function:
        """The casadi function for ``n`` plants in one call (``Function.map(n)``)."""
        if n == 1:
            return self.fn
        if n not in self._maps:
            self._maps[n] = self.fn.map(n)
        return self._maps[n]

    def _compile(self) -> None:
        self._lib = compiled.compile_functions([self.fn], "mtb_step", ("-O2",))
        self._raw = None if self._lib is None else self._lib.raw(self.fn.name())

    def bind(self, x: np.ndarray, u: np.ndarray, p: np.ndarray,
             x_next: np.ndarray, y: np.ndarray):
        """Return a zero-argument callable evaluating the step on these buffers.

        The buffers hold ``N`` plants as C-contiguous float64 arrays of shape
        ``(N, n_x)``, ``(N, n_u)``, ``(N, n_p)``, ``(N, n_x)``, ``(N, n_y)`` (for
        ``N = 1`` also 1-D). The callable writes ``x_next`` and ``y`` in place.
        """
        arrays = (x, u, p, x_next, y)
        for a in arrays:
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise ValueError("buffers must be C-contiguous float64 arrays")
        n = 1 if x.ndim == 1 else x.shape[0]
        if self._raw is not None:
            if n == 1:
                return self._raw.bind([x, u, p], [x_next, y])
            # N plants: one C loop over the rows (no compile per batch size)
            return self._raw.bind_batch([x, u, p], [x_next, y])
        fn = self.mapped(n)
        xT = x.reshape(n, -1)
        uT, pT = u.reshape(n, -1), p.reshape(n, -1)
        xnT, yT = x_next.reshape(n, -1), y.reshape(n, -1)

        def call_casadi() -> None:
            xn, yy = fn(xT.T, uT.T, pT.T)
            xnT[...] = np.asarray(xn).T
            yT[...] = np.asarray(yy).T

        return call_casadi


_CACHE: dict[tuple, CompiledStep] = {}


def compiled_step(model: SymbolicModel, dt: float, n_sub: int, outputs: Sequence[str],
                  use_cc: bool | None = None) -> CompiledStep:
    """Return the (module-level cached) :class:`CompiledStep` for this configuration."""
    key = (id(model), model.name, float(dt), int(n_sub), tuple(outputs), use_cc)
    if key not in _CACHE:
        _CACHE[key] = CompiledStep(model, dt, n_sub, outputs, use_cc)
    return _CACHE[key]


def clear_cache() -> None:
    """Forget the in-process compiled functions (the on-disk libraries stay)."""
    _CACHE.clear()
