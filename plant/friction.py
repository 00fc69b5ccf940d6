"""Friction submodel: Coulomb friction with a velocity-dependent coefficient.

- The field-test fit (2.3) with Table 2.2 (levels high/mean/low); the speed inside the
  fit is in km/h, the functions here take m/s and convert.
- Its exact derivative k_mu = dmu/dv (s/m).
- The linearised law mu~_G + k_mu (v_slide - v~) of the simple models (Section 3.1.1).
- A regularised speed magnitude sqrt(v_x^2 + v_y^2 + v_eps^2) for integration near
  standstill; with v_eps = 0 it is the exact magnitude.

All functions accept floats, numpy arrays and casadi expressions.
"""

from __future__ import annotations

from dataclasses import dataclass

from plant.errors import ModelError, unknown_choice
from plant.units import KMH

__all__ = [
    "MU_FIT_LEVELS",
    "MuFit",
    "friction_coefficient",
    "mu_fit",
    "mu_fit_slope",
    "mu_linear",
    "speed_magnitude",
]


@dataclass(frozen=True)
class MuFit:
    """Coefficients of the friction fit (2.3), Table 2.2.

    mu_G(v) = k_level / (a_1 (v_0 + v) + a_0) with v and v_0 in km/h.

    Attributes
    ----------
    k_level : float
        Level factor (-): 1.20 high, 1.00 mean, 0.833 low.
    a0 : float
        Constant a_0 (-). Table 2.2: 2.
    a1 : float
        Coefficient a_1 (h/km). Table 2.2: 0.08.
    v0 : float
        Speed offset v_0 (km/h). Table 2.2: 10.
    """

    k_level: float
    a0: float = 2.0
    a1: float = 0.08
    v0: float = 10.0


MU_FIT_LEVELS: dict[str, MuFit] = {
    "high": MuFit(1.20),
    "mean": MuFit(1.00),
    "low": MuFit(0.833),
}
"""Table 2.2 of the thesis."""


def _fit(level: str | MuFit) -> MuFit:
    if isinstance(level, MuFit):
        return level
    try:
        return MU_FIT_LEVELS[level]
    except KeyError:
        raise unknown_choice("friction level", level, MU_FIT_LEVELS) from None


def mu_fit(v, level: str | MuFit = "mean", k_level=None):
    """Friction coefficient of the fit (2.3) at sliding speed ``v`` (m/s).

    Parameters
    ----------
    v : float, array or casadi expression
        Sliding speed magnitude (m/s), >= 0.
    level : {"high", "mean", "low"} or MuFit
        Table 2.2 row.
    k_level : optional
        Overrides the row's level factor (may be symbolic).
    """
    fit = _fit(level)
    k = fit.k_level if k_level is None else k_level
    return k / (fit.a1 * (fit.v0 + v / KMH) + fit.a0)


def mu_fit_slope(v, level: str | MuFit = "mean", k_level=None):
    """Exact derivative dmu/dv (s/m) of the fit (2.3) at ``v`` (m/s); negative."""
    fit = _fit(level)
    k = fit.k_level if k_level is None else k_level
    den = fit.a1 * (fit.v0 + v / KMH) + fit.a0
    return -k * fit.a1 / KMH / den**2


def mu_linear(v_slide, mu_G, k_mu, v_ref):
    """Linearised law mu~_G + k_mu (v_slide - v~) of Section 3.1.1 (-)."""
    return mu_G + k_mu * (v_slide - v_ref)


def speed_magnitude(v_x, v_y=0.0, v_eps=0.0):
    """Regularised sliding-speed magnitude sqrt(v_x^2 + v_y^2 + v_eps^2) (m/s).

    With ``v_eps = 0`` this is the exact magnitude (not differentiable at 0); a small
    ``v_eps`` (e.g. 0.05 m/s) smooths Coulomb friction at standstill for integration,
    at the price of a viscous-like friction below about ``v_eps``.
    """
    return (v_x**2 + v_y**2 + v_eps**2) ** 0.5


def friction_coefficient(v_abs, law: str, *, mu_G=None, k_mu=None, v_ref=None,
                         level: str = "mean", k_level=None, table=None):
    """Friction coefficient at sliding-speed magnitude ``v_abs`` (m/s) for ``law``.

    ``law == "linear"`` needs ``mu_G``, ``k_mu`` and ``v_ref`` (the speed the linear law
    is expanded about); ``law == "fit"`` uses (2.3) at ``level``; ``law == "table"``
    uses the tabulated μ(v) ``table`` (:class:`plant.friction_table.MuTable`, a casadi
    B-spline inside symbolic models, so k_μ = dμ/dv comes from AD).
    """
    if law == "linear":
        return mu_linear(v_abs, mu_G, k_mu, v_ref)
    if law == "fit":
        return mu_fit(v_abs, level, k_level)
    if law == "table":
        if table is None:
            raise ModelError("friction law 'table' needs a mu table (parameter mu_table)")
        return table(v_abs)
    raise unknown_choice("friction law", law, ("linear", "fit", "table"))
