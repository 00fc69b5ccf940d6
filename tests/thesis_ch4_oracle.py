"""Independent closed forms of thesis chapter 4, used only as test oracles.

Written from the printed equations (4.1)-(4.9), (4.35)-(4.38) with the readings of
docs/model_notes.md, in plain numpy and without any import from the plant package, so that the
AD linearisation of the symbolic model is checked against a separate implementation.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq


def air_gap(alpha, P):
    y = P["l"] * alpha
    return P["a_hyp"] * np.sqrt(P["b_hyp"] ** 2 + y**2) / P["b_hyp"] + 2 * P["z0"] + P["a_hyp0"]


def ds_dalpha(alpha, P):
    y = P["l"] * alpha
    return P["l"] * P["a_hyp"] * y / (P["b_hyp"] * np.sqrt(P["b_hyp"] ** 2 + y**2))


def d2s_dalpha2(alpha, P):
    y = P["l"] * alpha
    return P["l"] ** 2 * P["a_hyp"] * P["b_hyp"] / (P["b_hyp"] ** 2 + y**2) ** 1.5


def derived(P):
    I = P["m_MG"] * P["a"] ** 2
    c = P["C_rot"] * P["c_rot0"]
    w0 = np.sqrt(c / I)
    d = 2 * w0 * P["D"]  # printed reading of (3.2)/(4.19)
    return I, c, d


def steady_state(P):
    """(alpha~, phi~) from (4.1)/(4.2) by a scalar root search in alpha."""
    _I, c, _d = derived(P)
    mu0A = P["mu0"] * P["A"]

    def phi_of(alpha):
        return P["N"] * P["u_src"] / P["R_el"] / (P["R_m0"] + air_gap(alpha, P) / mu0A)

    def residual(alpha):
        phi = phi_of(alpha)
        return c * alpha - phi**2 * P["a"] * P["mu_G"] / mu0A + phi**2 / (2 * mu0A) * ds_dalpha(
            alpha, P
        )

    alpha = brentq(residual, -0.2, 0.2, xtol=1e-16, rtol=1e-15)
    return alpha, phi_of(alpha)


def coefficients(P):
    """a21, a22, a23, a31, a33, b3 of (4.4)-(4.9) and e of (4.37)."""
    I, c, d = derived(P)
    mu0A = P["mu0"] * P["A"]
    alpha, phi = steady_state(P)
    s1 = ds_dalpha(alpha, P)
    s2 = d2s_dalpha2(alpha, P)
    el = P["N"] ** 2 / P["R_el"] + P["G"]
    return {
        "a21": (c + phi**2 / (2 * mu0A) * s2) / I,
        "a22": (d + phi**2 * P["a"] ** 2 * P["k_mu"] / mu0A) / I,
        "a23": (phi / mu0A * (s1 - 2 * P["a"] * P["mu_G"])) / I,
        "a31": (phi / mu0A * s1) / el,
        "a33": (P["R_m0"] + air_gap(alpha, P) / mu0A) / el,
        "b3": P["N"] / (P["R_el"] * P["G"] + P["N"] ** 2),
        "e": P["N"] ** 2 / (2 * P["G"] * P["R_el"]),
        "alpha": alpha,
        "phi": phi,
    }


def single_matrices(P):
    """A and b of (4.3)."""
    k = coefficients(P)
    A = np.array(
        [[0, 1, 0], [-k["a21"], -k["a22"], -k["a23"]], [-k["a31"], 0, -k["a33"]]], dtype=float
    )
    b = np.array([0, 0, k["b3"]], dtype=float)
    return A, b


def double_matrices(P, series: bool, c_x=None, d_x=None):
    """A_d,s (4.35) or A_d,p (4.38) and b_d (4.36)."""
    k = coefficients(P)
    _I, c, d = derived(P)
    b2 = P["b"] ** 2
    c_x = c / (2 * b2) if c_x is None else c_x
    d_x = d / (2 * b2) if d_x is None else d_x
    ms = 2 * P["m_MG"] * P["a"] ** 2
    kc = (c - 2 * c_x * b2) / ms
    kd = (d - 2 * d_x * b2) / ms
    e = k["e"] if series else 0.0
    a21, a22, a23, a31, a33 = (k[n] for n in ("a21", "a22", "a23", "a31", "a33"))
    A = np.array(
        [
            [0, 1, 0, 0, 0, 0],
            [-a21 + kc, -a22 + kd, -a23, -kc, -kd, 0],
            [-a31 * (1 + e), 0, -a33 * (1 + e), a31 * e, 0, a33 * e],
            [0, 0, 0, 0, 1, 0],
            [-kc, -kd, 0, -a21 + kc, -a22 + kd, -a23],
            [a31 * e, 0, a33 * e, -a31 * (1 + e), 0, -a33 * (1 + e)],
        ],
        dtype=float,
    )
    b = np.array([0, 0, k["b3"], 0, 0, k["b3"]], dtype=float)
    return A, b


def criterion_monotone(k):
    """(4.16): a21 a33 - a23 a31."""
    return k["a21"] * k["a33"] - k["a23"] * k["a31"]


def criterion_oscillatory(k):
    """(4.17): a23 a31 + a22 (a21 + a22 a33 + a33^2)."""
    return k["a23"] * k["a31"] + k["a22"] * (k["a21"] + k["a22"] * k["a33"] + k["a33"] ** 2)


def criterion_series_oscillatory(k):
    """(4.40) for 2 c_x b^2 = c_rot."""
    a21, a22, a23, a31, a33, e = (k[n] for n in ("a21", "a22", "a23", "a31", "a33", "e"))
    return (
        a23 * a31
        + a22 * (a21 + a22 * a33 + a33**2)
        + 4 * a22 * a33**2 * e**2
        + (2 * a31 * a23 + 2 * a22**2 * a33 + 4 * a22 * a33**2) * e
    )
