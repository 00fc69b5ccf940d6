"""Tabulated friction law μ(v) from measurements (``friction_law = "table"``).

A brake engineer's own friction characteristic, e.g. from a test bench, as a CSV file
with the sliding speed in km/h and the friction (or brake-force) coefficient:

    v_kmh,mu
    0,0.36
    10,0.30
    ...

:class:`MuTable` holds the points and evaluates μ(v) and its slope k_μ = dμ/dv (s/m) on
floats, numpy arrays and casadi expressions. On casadi it is a cubic B-spline
interpolant (``casadi.interpolant(..., "bspline")``) inside the one symbolic model, so
linearisation (exact AD Jacobian, k_μ included), steady states, simulation, energy and
the environments all use the same law. Outside the table μ is held at the end values
(the spline is evaluated at the clamped speed); numpy evaluations use the same spline
(scipy ``make_interp_spline`` of degree 3 with not-a-knot ends, as casadi's bspline
interpolant), so both agree to round-off.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from plant.errors import ParameterError
from plant.units import KMH

__all__ = ["MuTable", "load_mu_table"]

_V_NAMES = ("v_kmh", "v", "speed_kmh", "speed")
_MU_NAMES = ("mu", "mu_G", "f_MG", "friction")


@dataclass(frozen=True)
class MuTable:
    """Friction coefficient against sliding speed, tabulated.

    Attributes
    ----------
    v : tuple of float
        Sliding speeds (m/s), strictly increasing, at least 4 points (cubic spline).
    mu : tuple of float
        Friction coefficients (-), >= 0.
    source : str
        Where the table came from (file name), for messages and exports.
    """

    v: tuple[float, ...]
    mu: tuple[float, ...]
    source: str = ""

    def __post_init__(self) -> None:
        v = np.asarray(self.v, dtype=float)
        mu = np.asarray(self.mu, dtype=float)
        where = f" ({self.source})" if self.source else ""
        if v.ndim != 1 or v.size != mu.size:
            raise ParameterError(f"mu table{where}: {v.size} speeds but {mu.size} values")
        if v.size < 4:
            raise ParameterError(f"mu table{where}: needs at least 4 points, got {v.size}")
        if not (np.all(np.isfinite(v)) and np.all(np.isfinite(mu))):
            raise ParameterError(f"mu table{where}: speeds and values must be finite")
        if np.any(np.diff(v) <= 0):
            raise ParameterError(f"mu table{where}: speeds must increase strictly")
        if v[0] < 0 or np.any(mu < 0):
            raise ParameterError(f"mu table{where}: speeds and mu must be >= 0")

    @classmethod
    def from_csv(cls, path: str | Path) -> MuTable:
        """Read a CSV with a speed column (km/h: ``v_kmh``, ``v`` or ``speed``) and a
        friction column (``mu``, ``mu_G``, ``f_MG`` or ``friction``)."""
        p = Path(path)
        try:
            text = p.read_text("utf-8")
        except OSError as exc:
            raise ParameterError(f"mu table {str(p)!r} cannot be read: {exc}") from None
        return cls.from_csv_text(text, p.name)

    @classmethod
    def from_csv_text(cls, text: str, source: str = "") -> MuTable:
        """Parse CSV text (see :meth:`from_csv`)."""
        rows = list(csv.reader(io.StringIO(text)))
        rows = [r for r in rows if r and not r[0].lstrip().startswith("#")]
        if not rows:
            raise ParameterError(f"mu table {source!r} is empty")
        head = [h.strip() for h in rows[0]]
        try:
            iv = next(i for i, h in enumerate(head) if h in _V_NAMES)
            im = next(i for i, h in enumerate(head) if h in _MU_NAMES)
        except StopIteration:
            raise ParameterError(
                f"mu table {source!r}: header {head} needs a speed column "
                f"({', '.join(_V_NAMES)}; km/h) and a friction column "
                f"({', '.join(_MU_NAMES)})") from None
        try:
            data = np.array([[float(r[iv]), float(r[im])] for r in rows[1:]])
        except (ValueError, IndexError) as exc:
            raise ParameterError(f"mu table {source!r}: bad number ({exc})") from None
        if data.size == 0:
            raise ParameterError(f"mu table {source!r} has a header but no rows")
        return cls(tuple(data[:, 0] * KMH), tuple(data[:, 1]), source)

    @property
    def key(self) -> str:
        """A short content hash (model caches and exports)."""
        import hashlib

        h = hashlib.sha1(np.asarray([self.v, self.mu]).tobytes()).hexdigest()
        return h[:12]

    def _spline(self):
        return _numpy_spline(self.v, self.mu)

    def casadi_function(self):
        """``mu(v)`` as a casadi B-spline interpolant (one input, m/s)."""
        return _casadi_spline(self.v, self.mu)

    def __call__(self, v):
        """μ at sliding speed ``v`` (m/s); clamped to the table's speed range."""
        lo, hi = self.v[0], self.v[-1]
        if _is_casadi(v):
            import casadi as ca

            return self.casadi_function()(ca.fmin(ca.fmax(v, lo), hi))
        return self._spline()(np.clip(np.asarray(v, dtype=float), lo, hi))

    def slope(self, v):
        """k_μ = dμ/dv (s/m) at ``v`` (m/s); 0 outside the table."""
        if _is_casadi(v):
            import casadi as ca

            x = ca.MX.sym("v") if isinstance(v, ca.MX) else ca.SX.sym("v")
            f = ca.Function("dmu", [x], [ca.jacobian(self(x), x)])
            return f(v)
        vv = np.asarray(v, dtype=float)
        inside = (vv >= self.v[0]) & (vv <= self.v[-1])
        return np.where(inside, self._spline().derivative()(np.clip(vv, self.v[0],
                                                                      self.v[-1])), 0.0)


def _is_casadi(v) -> bool:
    mod = type(v).__module__
    return mod.startswith("casadi")


@lru_cache(maxsize=32)
def _numpy_spline(v: tuple[float, ...], mu: tuple[float, ...]):
    from scipy.interpolate import make_interp_spline

    return make_interp_spline(np.asarray(v), np.asarray(mu), k=3)


@lru_cache(maxsize=32)
def _casadi_spline(v: tuple[float, ...], mu: tuple[float, ...]):
    import casadi as ca

    return ca.interpolant("mu_table", "bspline", [list(v)], list(mu))


@lru_cache(maxsize=32)
def _load(path: str, mtime_ns: int) -> MuTable:
    return MuTable.from_csv(path)


def load_mu_table(path: str | Path) -> MuTable:
    """:meth:`MuTable.from_csv`, cached while the file is unchanged."""
    p = Path(path)
    try:
        mtime = p.stat().st_mtime_ns
    except OSError as exc:
        raise ParameterError(f"mu table {str(p)!r} cannot be read: {exc}") from None
    return _load(str(p.resolve()), mtime)
