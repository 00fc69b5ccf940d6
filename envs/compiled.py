"""Compiled evaluation of the environments' casadi functions on numpy buffers.

:class:`CompiledFunction` wraps a casadi function (the control-period kernel of
:mod:`envs.kernel`) and evaluates it for one plant or for N plants in one call.
Evaluation avoids casadi's per-call ``DM`` conversions: the function is generated as C
and compiled by :mod:`plant.compiled` (the suite's one compile cache, keyed by a hash of
the source, so a changed model rebuilds) and called through ``ctypes`` on numpy
buffers; N plants run as one C loop over the rows, so plant k of a batch equals a
single call on row k bit for bit. Without a C compiler (or with ``MTBCTL_COMPILE=0``,
the one switch of every compiled path, or ``use_cc=False``) the plain casadi function
(its ``map(N)`` for batches) is used instead: same numbers to round-off, several times
slower.

:func:`compiled_function` caches one instance per configuration key in the process, so
every environment instance of a configuration shares it.

Stiffness (measured on ``single``/``thesis-ch4``): the eigenvalues at the operating point
are -45 s⁻¹ (flux/eddy-current time constant ≈ 22 ms) and 1.3 ± 165i s⁻¹ (26 Hz mode), so
explicit RK4 with h = 1 ms has |λ h| ≤ 0.17, far inside its stability region; no
implicit method is needed for the lever models (the converter lag T_conv = 1 ms adds
-1000 s⁻¹: |λ h| = 1, still inside RK4's region).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from plant import compiled

__all__ = ["CompiledFunction", "cache_dir", "clear_cache", "compiled_function"]


def cache_dir() -> Path:
    """Directory of the compiled shared libraries (:func:`plant.compiled.cache_dir`)."""
    return compiled.cache_dir()


class CompiledFunction:
    """A casadi function callable on numpy buffers, for one row or N rows per call.

    Parameters
    ----------
    fn : casadi.Function
        Dense inputs and outputs (vectors).
    use_cc : bool, optional
        Compile to C and call through ctypes (default: :func:`plant.compiled.enabled`,
        a compiler is found and ``MTBCTL_COMPILE`` is not ``0``).

    Attributes
    ----------
    backend : {"cc", "casadi"}
        The evaluation path in use.
    """

    def __init__(self, fn: ca.Function, use_cc: bool | None = None,
                 extra: Sequence[ca.Function] = (), c_source: str = "") -> None:
        self.fn = fn
        self.n_in, self.n_out = int(fn.n_in()), int(fn.n_out())
        self.sz_iw, self.sz_w = int(fn.sz_iw()), int(fn.sz_w())
        self.extra = {f.name(): f for f in extra}
        self._maps: dict[int, ca.Function] = {}
        self._raw: compiled.RawFunction | None = None
        self._lib: compiled.Library | None = None
        self._has_driver = bool(c_source)
        if use_cc is None:
            use_cc = compiled.enabled()
        self.backend = "casadi"
        if use_cc:
            lib = compiled.compile_functions([fn, *extra], "mtb_env", ("-O2",),
                                             c_source=c_source)
            if lib is not None:
                self._lib = lib
                self._raw = lib.raw(fn.name())
                self.backend = "cc"

    def driver(self):
        """The ctypes entry point ``<name>_drive(n, buffers, cfg, prm) -> int`` of the
        hand-written C compiled with the function (:mod:`envs.driver`), or None (no
        compiled library, or no driver source)."""
        if self._lib is None or not self._has_driver:
            return None
        import ctypes

        cfun = self._lib.symbol(f"{self.fn.name()}_drive")
        cfun.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        cfun.restype = ctypes.c_int
        return cfun

    def bind_extra(self, name: str, *arrays: np.ndarray) -> Callable[[], None]:
        """:meth:`bind` for one of the ``extra`` functions compiled with this one."""
        fn = self.extra[name]
        if self._lib is not None:
            return self._lib.raw(name).bind(list(arrays[:fn.n_in()]),
                                            list(arrays[fn.n_in():]))
        return CompiledFunction(fn, use_cc=False).bind(*arrays)

    def mapped(self, n: int) -> ca.Function:
        """The casadi function for ``n`` rows in one call (``Function.map(n)``)."""
        if n == 1:
            return self.fn
        if n not in self._maps:
            self._maps[n] = self.fn.map(n)
        return self._maps[n]

    def bind(self, *arrays: np.ndarray) -> Callable[[], None]:
        """Return a zero-argument callable evaluating the function on these buffers.

        ``arrays`` are the inputs then the outputs, each a C-contiguous float64 array of
        shape ``(N, size)`` for N rows (for ``N = 1`` also 1-D). The callable writes the
        outputs in place.
        """
        if len(arrays) != self.n_in + self.n_out:
            raise ValueError(f"bind needs {self.n_in} inputs and {self.n_out} outputs")
        for a in arrays:
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise ValueError("buffers must be C-contiguous float64 arrays")
        first = arrays[0]
        n = 1 if first.ndim == 1 else first.shape[0]
        ins, outs = list(arrays[:self.n_in]), list(arrays[self.n_in:])
        if self._raw is not None:
            if n == 1 and first.ndim == 1:
                return self._raw.bind(ins, outs)
            return self._raw.bind_batch(ins, outs)
        fn = self.mapped(n)
        ins_T = [a.reshape(n, -1) for a in ins]
        outs_T = [a.reshape(n, -1) for a in outs]

        def call_casadi() -> None:
            res = fn(*(a.T for a in ins_T))
            if self.n_out == 1:
                res = (res,)
            for dst, val in zip(outs_T, res, strict=True):
                dst[...] = np.asarray(val).T

        return call_casadi


_CACHE: dict[tuple, CompiledFunction] = {}


def compiled_function(key: tuple, build: Callable[[], ca.Function],
                      use_cc: bool | None = None,
                      with_extra: Callable[[ca.Function], tuple[Sequence[ca.Function], str]]
                      | None = None) -> CompiledFunction:
    """Return the (module-level cached) :class:`CompiledFunction` of ``key``.

    ``build()`` returns the casadi function; it is called only on a cache miss.
    ``with_extra(fn)`` returns further functions and hand-written C compiled into the
    same library (:class:`CompiledFunction`'s ``extra`` and ``c_source``).
    """
    full = (*key, use_cc)
    if full not in _CACHE:
        fn = build()
        extra, src = with_extra(fn) if with_extra is not None else ((), "")
        _CACHE[full] = CompiledFunction(fn, use_cc, extra, src)
    return _CACHE[full]


def clear_cache() -> None:
    """Forget the in-process compiled functions (the on-disk libraries stay)."""
    _CACHE.clear()
