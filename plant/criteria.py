"""Characteristic polynomial, Stodola and Hurwitz criteria, thesis coefficients.

- :func:`characteristic_polynomial`, :func:`hurwitz_matrix`, :func:`hurwitz_minors`,
  :func:`stodola`, :func:`hurwitz_stable` work for any order. The minors come from
  :func:`hurwitz_minors_exact`: the Routh recursion (H_k = H_(k-1) r_k) in
  :data:`HURWITZ_DIGITS`-digit arithmetic (mpmath, unbounded exponent), from the
  coefficients or, better for large models, from the eigenvalues (the polynomial is then
  expanded in the same precision and never overflows). In float64 the minors of an
  72-state model overflow (H_k grows like |λ|^(k(k+1)/2)) and the float determinants of
  an order-40 Hurwitz matrix already get the signs wrong; :class:`HurwitzMinors` keeps the
  sign and log10|H_k| of every minor and the float value only where it is representable.
- :func:`block_coefficients` reads the thesis coefficients a21, a22, a23, a31, a33, b3
  of (4.3)-(4.9) off the AD system matrix (never re-derived by hand): in the
  symmetry-adapted coordinates of :mod:`plant.eigen` each pattern block of a lever model
  is the 3 x 3 matrix [[0, 1, 0], [-a21, -a22, -a23], [-a31, 0, -a33]].
- :func:`thesis_coefficients` gives the single-magnet coefficients (the symmetric block)
  and, for two-magnet models, the flux coupling e of (4.35)/(4.37): the asymmetric block
  of the series model has a31 (1 + 2e) and a33 (1 + 2e); e = 0 for the parallel model
  (A_d,p (4.38) has no coupling).
- :func:`monotone_criterion` (4.16)/(4.41), :func:`oscillatory_criterion`
  (4.17)/(4.42), and the series forms :func:`series_monotone` (4.39),
  :func:`series_oscillatory` (4.40), which equal (4.16)/(4.17) at e = 0.

All coefficient and criterion functions broadcast over leading axes of stacked matrices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mpmath
import numpy as np

from plant.eigen import sign_patterns, symmetry_basis
from plant.errors import ModelError
from plant.symbolic import SymbolicModel

__all__ = [
    "COEFFICIENT_NAMES",
    "HURWITZ_DIGITS",
    "HurwitzMinors",
    "block_coefficients",
    "characteristic_polynomial",
    "hurwitz_matrix",
    "hurwitz_minors",
    "hurwitz_minors_exact",
    "hurwitz_stable",
    "monotone_criterion",
    "oscillatory_criterion",
    "polynomial_from_coefficients",
    "series_monotone",
    "series_oscillatory",
    "stodola",
    "thesis_coefficients",
    "thesis_criteria",
]

COEFFICIENT_NAMES = ("a21", "a22", "a23", "a31", "a33", "b3")
"""Coefficients of the single-magnet matrices (4.3)/(4.4)-(4.9)."""


# --- polynomials -----------------------------------------------------------------------
def characteristic_polynomial(A: np.ndarray) -> np.ndarray:
    """Coefficients [1, a1, ..., an] of det(λI - A) (descending powers, real)."""
    return np.real(np.poly(np.asarray(A, dtype=float)))


def _normalised(coeffs) -> np.ndarray:
    c = np.atleast_1d(np.asarray(coeffs, dtype=float))
    if c.ndim != 1 or c.size < 2:
        raise ValueError("a polynomial needs at least two coefficients [a0, a1, ...]")
    if c[0] == 0:
        raise ValueError("leading coefficient a0 must not be zero")
    return c / c[0]


def hurwitz_matrix(coeffs) -> np.ndarray:
    """Hurwitz matrix of a0 λ^n + a1 λ^(n-1) + ... + an, as in (1.8)/(4.13).

    Entry (i, j) (1-based) is a_(2i - j), zero outside 0..n; for n = 3:
    [[a1, a0, 0], [a3, a2, a1], [0, 0, a3]].
    """
    c = np.atleast_1d(np.asarray(coeffs, dtype=float))
    n = c.size - 1
    if n < 1:
        raise ValueError("a polynomial needs at least two coefficients [a0, a1, ...]")
    H = np.zeros((n, n))
    for i in range(1, n + 1):
        for j in range(1, n + 1):
            k = 2 * i - j
            if 0 <= k <= n:
                H[i - 1, j - 1] = c[k]
    return H


HURWITZ_DIGITS = 60
"""Decimal digits of the Routh recursion of :func:`hurwitz_minors_exact`."""

_FLOAT_MAX_LOG10 = math.log10(np.finfo(float).max)


@dataclass(frozen=True)
class HurwitzMinors:
    """Hurwitz minors H_1 ... H_n (a0 normalised to 1) as sign and magnitude.

    Attributes
    ----------
    sign : numpy.ndarray of int
        Sign of each minor (+1, -1, 0).
    log10_abs : numpy.ndarray
        log10 |H_k| (``-inf`` where H_k = 0).
    """

    sign: np.ndarray
    log10_abs: np.ndarray

    @property
    def values(self) -> np.ndarray:
        """H_k as float64; ``±inf`` where |H_k| exceeds the float range."""
        with np.errstate(over="ignore"):
            mag = np.where(self.log10_abs < _FLOAT_MAX_LOG10,
                           10.0 ** np.minimum(self.log10_abs, _FLOAT_MAX_LOG10), np.inf)
        return np.where(self.sign == 0, 0.0, self.sign * mag)

    @property
    def finite_order(self) -> int:
        """Number of leading minors representable as float64 (all of them up to this k)."""
        bad = np.flatnonzero(~np.isfinite(self.values))
        return int(bad[0]) if bad.size else int(self.sign.size)

    def as_dict(self) -> dict:
        """JSON-ready: ``values`` (null where not representable), ``sign``,
        ``log10_abs`` (null for a zero minor), ``finite_order`` and ``note``."""
        vals = self.values
        n, m = int(self.sign.size), self.finite_order
        note = ("all minors finite" if m == n else
                f"H_{m + 1} ... H_{n} exceed the float64 range: null in 'values'; their "
                "signs and log10 magnitudes are exact")
        return {
            "values": [float(v) if math.isfinite(v) else None for v in vals],
            "sign": [int(v) for v in self.sign],
            "log10_abs": [float(v) if math.isfinite(v) else None for v in self.log10_abs],
            "finite_order": m,
            "note": note,
        }


def _mp_poly_from_roots(roots) -> list:
    """Real coefficients [1, a1, ..., an] of prod (λ - r) in mpmath precision."""
    c = [mpmath.mpc(1)]
    for r in np.asarray(roots, dtype=complex).ravel():
        rr = mpmath.mpc(float(r.real), float(r.imag))
        c = [*c, mpmath.mpc(0)]
        for k in range(len(c) - 1, 0, -1):
            c[k] -= rr * c[k - 1]
    return [mpmath.re(v) for v in c]


def _routh_minors(a: list) -> list:
    """H_1 ... H_n of the monic polynomial ``a`` (mpmath numbers) by the Routh recursion;
    a zero pivot falls back to determinants for the remaining orders."""
    n = len(a) - 1
    rows = [a[0::2], a[1::2]]
    minors = []
    h = mpmath.mpf(1)
    for k in range(1, n + 1):
        piv = rows[-1][0] if rows[-1] else mpmath.mpf(0)
        if piv == 0:
            H = mpmath.matrix(n, n)
            for i in range(n):
                for j in range(n):
                    q = 2 * (i + 1) - (j + 1)
                    if 0 <= q <= n:
                        H[i, j] = a[q]
            minors += [mpmath.det(H[:m, :m]) for m in range(k, n + 1)]
            return minors
        h *= piv
        minors.append(h)
        if k == n:
            break
        up, cur = rows[-2], rows[-1]
        nxt = []
        for j in range(len(up) - 1):
            c_next = cur[j + 1] if j + 1 < len(cur) else mpmath.mpf(0)
            nxt.append((piv * up[j + 1] - up[0] * c_next) / piv)
        rows.append(nxt)
    return minors


def hurwitz_minors_exact(coeffs=None, *, roots=None) -> HurwitzMinors:
    """Hurwitz minors H_1 ... H_n without overflow or float cancellation.

    Parameters
    ----------
    coeffs : array_like, optional
        [a0, a1, ..., an] (descending powers).
    roots : array_like, optional
        The polynomial's roots instead (e.g. the eigenvalues of A, 1/s): the monic
        polynomial is expanded in :data:`HURWITZ_DIGITS`-digit precision.

    Returns
    -------
    HurwitzMinors
    """
    with mpmath.workdps(HURWITZ_DIGITS):
        if roots is not None:
            a = _mp_poly_from_roots(roots)
        elif coeffs is not None:
            c = _normalised(coeffs)
            if not np.all(np.isfinite(c)):
                raise ValueError("polynomial coefficients are not finite; pass roots=")
            a = [mpmath.mpf(float(v)) for v in c]
        else:
            raise ValueError("pass coeffs or roots")
        if len(a) < 2:
            raise ValueError("a polynomial needs at least two coefficients [a0, a1, ...]")
        minors = _routh_minors(a)
        sign = np.array([int(mpmath.sign(h)) for h in minors], dtype=int)
        log10 = np.array([float(mpmath.log10(abs(h))) if h != 0 else -np.inf
                          for h in minors])
    return HurwitzMinors(sign, log10)


def hurwitz_minors(coeffs) -> np.ndarray:
    """Leading principal minors H_1 ... H_n of the Hurwitz matrix (a0 normalised to 1),
    as float64 (``±inf`` beyond the float range; :func:`hurwitz_minors_exact` keeps
    sign and magnitude)."""
    return hurwitz_minors_exact(coeffs).values


def hurwitz_stable(coeffs) -> bool:
    """True if every Hurwitz minor is positive (all roots in the open left half-plane)."""
    return bool(np.all(hurwitz_minors_exact(coeffs).sign > 0))


def stodola(coeffs) -> bool:
    """Stodola's necessary condition (1.7): all coefficients positive (a0 > 0)."""
    return bool(np.all(_normalised(coeffs) > 0))


def polynomial_from_coefficients(c: dict) -> np.ndarray:
    """[1, a1, a2, a3] of (4.12) from the coefficients a21 ... a33."""
    return np.array([
        1.0,
        c["a22"] + c["a33"],
        c["a33"] * c["a22"] + c["a21"],
        c["a33"] * c["a21"] - c["a31"] * c["a23"],
    ])


# --- coefficients ----------------------------------------------------------------------
def _check_lever(model: SymbolicModel) -> None:
    kinds = [model.state_names[i].split("_")[0] for i in
             (model.magnet_states[0] if model.magnet_states else range(model.n_states))]
    if kinds != ["alpha", "omega", "phi"]:
        raise ModelError(
            f"thesis coefficients need magnets with states (alpha, omega, phi); model "
            f"{model.name!r} has {kinds}"
        )


def block_coefficients(A: np.ndarray, B: np.ndarray | None, model: SymbolicModel) -> dict:
    """Coefficients a21 ... a33 (and b3) of each pattern block of ``A``.

    Parameters
    ----------
    A : numpy.ndarray
        System matrix, (n, n) or stacked (..., n, n).
    B : numpy.ndarray or None
        Input matrix, (n, 1) or (..., n, 1); b3 is the flux row of the first magnet.
    model : SymbolicModel
        A lever model (states alpha, omega, phi per magnet).

    Returns
    -------
    dict of str to dict of str to float or numpy.ndarray
        Pattern name -> coefficient name -> value.
    """
    _check_lever(model)
    basis = symmetry_basis(model.n_states, model.magnet_states, sign_patterns(model))
    A = np.asarray(A, dtype=float)
    Ap = A if _is_identity(basis.T) else basis.T @ A @ basis.T.T
    out = {}
    for name, b in zip(basis.names, basis.blocks):
        ia, iw, ip = (int(i) for i in b)
        c = {
            "a21": -Ap[..., iw, ia], "a22": -Ap[..., iw, iw], "a23": -Ap[..., iw, ip],
            "a31": -Ap[..., ip, ia], "a33": -Ap[..., ip, ip],
        }
        if B is not None:
            phi0 = model.magnet_states[0][2] if model.magnet_states else 2
            c["b3"] = np.asarray(B, dtype=float)[..., phi0, 0]
        out[name] = c
    return out


def _is_identity(T: np.ndarray) -> bool:
    return T.shape[0] == T.shape[1] and bool(np.array_equal(T, np.eye(T.shape[0])))


def thesis_coefficients(
    A: np.ndarray, B: np.ndarray | None, model: SymbolicModel, blocks: dict | None = None
) -> dict:
    """The thesis coefficients a21, a22, a23, a31, a33, b3 (and e) from the AD matrices.

    For two-magnet models the coefficients are those of the symmetric block (identical
    to the single magnet's, (4.35)/(4.38)) and e = (a33_asym / a33_sym - 1) / 2 is the
    flux coupling of (4.35) (0 for the parallel model). ``blocks`` may pass the result
    of :func:`block_coefficients` to avoid computing it twice.
    """
    if blocks is None:
        blocks = block_coefficients(A, B, model)
    names = list(blocks)
    c = dict(blocks[names[0]])
    if len(model.magnet_states) == 2:
        c["e"] = (blocks[names[1]]["a33"] / c["a33"] - 1.0) / 2.0
    return c


# --- criteria --------------------------------------------------------------------------
def monotone_criterion(c: dict):
    """(4.16)/(4.41): a21 a33 - a23 a31 (> 0 for monotone stability)."""
    return c["a21"] * c["a33"] - c["a23"] * c["a31"]


def oscillatory_criterion(c: dict):
    """(4.17)/(4.42): a23 a31 + a22 (a21 + a22 a33 + a33^2) (> 0: no flutter)."""
    return c["a23"] * c["a31"] + c["a22"] * (c["a21"] + c["a22"] * c["a33"] + c["a33"] ** 2)


def series_monotone(c: dict, e):
    """(4.39): (2e + 1)(a21 a33 - a23 a31)."""
    return (2.0 * e + 1.0) * monotone_criterion(c)


def series_oscillatory(c: dict, e):
    """(4.40): (4.17) + 4 a22 a33^2 e^2 + (2 a31 a23 + 2 a22^2 a33 + 4 a22 a33^2) e."""
    a22, a23, a31, a33 = c["a22"], c["a23"], c["a31"], c["a33"]
    return (
        oscillatory_criterion(c)
        + 4.0 * a22 * a33**2 * e**2
        + (2.0 * a31 * a23 + 2.0 * a22**2 * a33 + 4.0 * a22 * a33**2) * e
    )


def thesis_criteria(c: dict) -> dict:
    """``monotone`` and ``oscillatory`` criteria in the thesis' closed forms.

    Single model: (4.16), (4.17). Double models: (4.39), (4.40) with the model's e (the
    parallel model has e = 0, which gives (4.41), (4.42)). The double-model forms assume
    2 c_x b^2 = c_rot, as the thesis does; the per-mode block criteria of
    :func:`block_coefficients` hold for any c_x.
    """
    e = c.get("e", 0.0)
    return {"monotone": series_monotone(c, e), "oscillatory": series_oscillatory(c, e)}
