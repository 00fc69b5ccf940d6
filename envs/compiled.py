"""Compiled evaluation of the environments' casadi functions on numpy buffers.

:class:`CompiledFunction` wraps a casadi function (the control-period kernel of
:mod:`envs.kernel`) and its ``map(N)`` batches. Evaluation avoids casadi's per-call
``DM`` conversions: the functions are generated as C (``casadi.CodeGenerator``),
compiled with ``cc -O2`` into a shared library (cached on disk under a hash of the
source, so a changed model rebuilds) and called through ``ctypes`` on numpy buffers.
Without a C compiler (or with ``MTBCTL_NO_CC=1``, or ``use_cc=False``) the plain casadi
function is used instead: same numbers to round-off, several times slower.

:func:`compiled_function` caches one instance per configuration key in the process, so
every environment instance of a configuration shares it.

Stiffness (measured on ``single``/``thesis-ch4``): the eigenvalues at the operating point
are -45 s⁻¹ (flux/eddy-current time constant ≈ 22 ms) and 1.3 ± 165i s⁻¹ (26 Hz mode), so
explicit RK4 with h = 1 ms has |λ h| ≤ 0.17, far inside its stability region; no
implicit method is needed for the lever models (the converter lag T_conv = 1 ms adds
-1000 s⁻¹: |λ h| = 1, still inside RK4's region).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["CompiledFunction", "cache_dir", "clear_cache", "compiled_function"]

_DP = ctypes.POINTER(ctypes.c_double)


def cache_dir() -> Path:
    """Directory of the compiled shared libraries (``MTBCTL_CACHE`` or ~/.cache/mtbctl)."""
    root = os.environ.get("MTBCTL_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "mtbctl"
    return base / "envs"


class CompiledFunction:
    """A casadi function (and its ``map(N)`` batches) callable on numpy buffers.

    Parameters
    ----------
    fn : casadi.Function
        Dense inputs and outputs (vectors).
    use_cc : bool, optional
        Compile to C and call through ctypes (default: if a compiler is found and
        ``MTBCTL_NO_CC`` is not set).

    Attributes
    ----------
    backend : {"cc", "casadi"}
        The evaluation path in use.
    """

    def __init__(self, fn: ca.Function, use_cc: bool | None = None) -> None:
        self.fn = fn
        self.n_in, self.n_out = int(fn.n_in()), int(fn.n_out())
        self._maps: dict[int, ca.Function] = {}
        self._lib = None
        self._cfuncs: dict[int, tuple] = {}
        if use_cc is None:
            use_cc = os.environ.get("MTBCTL_NO_CC", "") in ("", "0") and _compiler() is not None
        self.backend = "casadi"
        if use_cc:
            try:
                self._compile()
                self.backend = "cc"
            except (OSError, subprocess.CalledProcessError):
                self._lib = None

    def mapped(self, n: int) -> ca.Function:
        """The casadi function for ``n`` rows in one call (``Function.map(n)``)."""
        if n == 1:
            return self.fn
        if n not in self._maps:
            self._maps[n] = self.fn.map(n)
        return self._maps[n]

    def _compile(self, batches: Sequence[int] = ()) -> None:
        funcs = [self.fn] + [self.mapped(n) for n in sorted(set(batches)) if n > 1]
        cg = ca.CodeGenerator(self.fn.name(), {"with_header": False})
        for fn in funcs:
            cg.add(fn)
        src = cg.dump()
        digest = hashlib.sha256(src.encode()).hexdigest()[:20]
        target = cache_dir() / f"mtb_{digest}.so"
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=target.parent) as tmp:
                c_file = Path(tmp) / "mtb_fn.c"
                c_file.write_text(src)
                so = Path(tmp) / "mtb_fn.so"
                subprocess.run(
                    [_compiler(), "-O2", "-fPIC", "-shared", str(c_file), "-o", str(so)],
                    check=True, capture_output=True,
                )
                os.replace(so, target)  # atomic: no half-written library under the name
        self._lib = ctypes.CDLL(str(target))
        self._cfuncs = {}
        for fn in funcs:
            cfun = getattr(self._lib, fn.name())
            cfun.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
            cfun.restype = ctypes.c_int
            n = 1 if fn is self.fn else int(fn.name().split("_")[0][3:])
            self._cfuncs[n] = (cfun, int(fn.sz_arg()), int(fn.sz_res()),
                               int(fn.sz_iw()), int(fn.sz_w()))

    def bind(self, *arrays: np.ndarray):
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
        ins, outs = arrays[:self.n_in], arrays[self.n_in:]
        if self._lib is not None:
            if n not in self._cfuncs:
                self._compile((*tuple(k for k in self._cfuncs if k > 1), n))
            cfun, sz_arg, sz_res, sz_iw, sz_w = self._cfuncs[n]
            arg = (_DP * max(sz_arg, self.n_in))(*(a.ctypes.data_as(_DP) for a in ins))
            res = (_DP * max(sz_res, self.n_out))(*(a.ctypes.data_as(_DP) for a in outs))
            iw = np.zeros(max(sz_iw, 1), dtype=np.int64)
            w = np.zeros(max(sz_w, 1))
            keep = (arg, res, iw, w, arrays)  # keep the buffers alive with the closure
            a_p, r_p = ctypes.cast(arg, ctypes.c_void_p), ctypes.cast(res, ctypes.c_void_p)
            iw_p, w_p = iw.ctypes.data, w.ctypes.data

            def call() -> None:
                cfun(a_p, r_p, iw_p, w_p, 0)
                _ = keep

            return call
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


def _compiler() -> str | None:
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")


_CACHE: dict[tuple, CompiledFunction] = {}


def compiled_function(key: tuple, build, use_cc: bool | None = None) -> CompiledFunction:
    """Return the (module-level cached) :class:`CompiledFunction` of ``key``.

    ``build()`` returns the casadi function; it is called only on a cache miss.
    """
    full = (*key, use_cc)
    if full not in _CACHE:
        _CACHE[full] = CompiledFunction(build(), use_cc)
    return _CACHE[full]


def clear_cache() -> None:
    """Forget the in-process compiled functions (the on-disk libraries stay)."""
    _CACHE.clear()
