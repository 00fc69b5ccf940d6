"""H-infinity state feedback (controllers/hinf.py): independent oracles and the design."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.optimize as so

from controllers.catalogue import default_params, design_controller
from controllers.errors import DesignError
from controllers.hinf import (
    design_hinf,
    hinf_gain,
    hinf_norm,
    optimal_gamma,
    uncertainty_directions,
)
from controllers.lqr import design_lqr
from controllers.robust import envelope_abscissa, envelope_plants


def _scalar_oracle(a, b1, b2, q, r):
    """Optimal static-gain H-inf norm of the scalar loop, by direct minimisation.

    T_zw(z) = sqrt(q + r k^2) b1 / (z - (a - b2 k)), whose peak over |z| = 1 is
    sqrt(q + r k^2) |b1| / (1 - |a - b2 k|).
    """
    def norm(k):
        p = a - b2 * k
        return np.inf if abs(p) >= 1 else np.sqrt(q + r * k * k) * abs(b1) / (1 - abs(p))
    lo, hi = sorted(((a - 1) / b2, (a + 1) / b2))
    res = so.minimize_scalar(norm, bounds=(lo + 1e-12, hi - 1e-12), method="bounded",
                             options={"xatol": 1e-12})
    return res.fun, res.x


@pytest.mark.parametrize("a,b1,b2,q,r", [(1.3, 0.7, 0.5, 2.0, 0.3), (0.4, 1.5, -2.0, 0.1, 4.0),
                                         (-1.1, 0.2, 1.0, 1.0, 1.0)])
def test_scalar_optimal_gamma_matches_direct_minimisation(a, b1, b2, q, r):
    g_ref, k_ref = _scalar_oracle(a, b1, b2, q, r)
    s = optimal_gamma(*(np.array([[v]]) for v in (a, b1, b2, q, r)), rtol=1e-9)
    assert s.gamma == pytest.approx(g_ref, rel=1e-6)
    assert s.K[0, 0] == pytest.approx(k_ref, rel=1e-3)


def _random_plant(seed, n=6, m=2, p=2):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) * 0.5
    return A, rng.normal(size=(n, p)) * 0.3, rng.normal(size=(n, m)), np.eye(n), np.eye(m)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_large_gamma_is_the_discrete_lqr(seed):
    A, B1, B2, Q, R = _random_plant(seed)
    X = sla.solve_discrete_are(A, B2, Q, R)
    K_lqr = np.linalg.solve(R + B2.T @ X @ B2, B2.T @ X @ A)
    s = hinf_gain(A, B1, B2, Q, R, 1e7)
    assert s is not None
    np.testing.assert_allclose(s.K, K_lqr, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 3])
def test_closed_loop_norm_is_below_gamma_and_gamma_opt_is_tight(seed):
    A, B1, B2, Q, R = _random_plant(seed)
    opt = optimal_gamma(A, B1, B2, Q, R, rtol=1e-6)
    assert hinf_gain(A, B1, B2, Q, R, 0.99 * opt.gamma) is None
    for g in (1.05 * opt.gamma, 3.0 * opt.gamma):
        s = hinf_gain(A, B1, B2, Q, R, g)
        C = np.vstack([sla.sqrtm(Q).real, -sla.sqrtm(R).real @ s.K])
        nrm = hinf_norm(A - B2 @ s.K, B1, C)
        assert nrm < g
    C = np.vstack([np.eye(6), -opt.K])
    assert hinf_norm(A - B2 @ opt.K, B1, C) == pytest.approx(opt.gamma, rel=2e-3)


def test_hinf_norm_of_a_lightly_damped_mode():
    # resonance of a 0.1 %-damped oscillator, ZOH at 1 ms: the peak must be found
    w0, zeta, T = 2 * np.pi * 28.0, 1e-3, 1e-3
    Ac = np.array([[0.0, 1.0], [-w0 ** 2, -2 * zeta * w0]])
    Ad = sla.expm(Ac * T)
    Bd = np.linalg.solve(Ac, (Ad - np.eye(2))) @ np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    w = np.linspace(0.99, 1.01, 200001) * w0 * T
    M = np.exp(1j * w)[:, None, None] * np.eye(2) - Ad
    ref = float(np.abs(C @ np.linalg.solve(M, np.broadcast_to(Bd, (w.size, 2, 1)))).max())
    assert hinf_norm(Ad, Bd, C) == pytest.approx(ref, rel=1e-6)


def test_uncertainty_directions_span_the_grid_changes():
    rng = np.random.default_rng(4)
    from controllers.robust import GridPlant
    A0 = rng.normal(size=(5, 5))
    u = rng.normal(size=5)
    grid = [GridPlant(v, "mean", None, None, A0 + c * np.outer(u, rng.normal(size=5)),
                      np.zeros((5, 1))) for v, c in ((1, 0.0), (2, 0.5), (3, -1.0))]
    B1 = uncertainty_directions(grid, 0, np.ones(5), rank=1)
    cos = abs(B1[:, 0] @ u) / np.linalg.norm(B1[:, 0]) / np.linalg.norm(u)
    assert cos == pytest.approx(1.0, abs=1e-12)
    assert uncertainty_directions(grid, 0, np.ones(5), rank=9).shape == (5, 1)
    with pytest.raises(DesignError, match="rank"):
        uncertainty_directions(grid, 0, np.ones(5), rank=0)
    with pytest.raises(DesignError, match="does not change"):
        uncertainty_directions(grid[:1], 0, np.ones(5))


def test_design_hinf_on_the_double_series_envelope():
    p = default_params("double-series")
    nominal, lp, model = design_controller("lqr-both", "double-series", p, "brake-mean")
    grid = envelope_plants(model, p, (3, 5, 10, 20, 40), ("high", "mean"))
    K0_re = envelope_abscissa(nominal.K, grid, nominal.controlled, 1e-3).max()
    c = design_hinf(nominal, lp, grid, margin=0.2)
    info = c.design_info
    assert info["type"] == "hinf" and info["gamma"] >= info["gamma_opt"]
    assert info["max_re_nominal_grid"] == pytest.approx(K0_re)
    re = envelope_abscissa(c.K, grid, c.controlled, 1e-3).max()
    assert re == pytest.approx(info["max_re_grid"])
    assert info["met"] == (re <= -0.2)
    # the fixed LQR is unstable on this grid (docs/envelope.md); the H-inf gain is not
    assert K0_re > 0 and info["met"]
    with pytest.raises(DesignError, match="discrete"):
        design_hinf(design_lqr(lp, "both", margins=False), lp, grid)
