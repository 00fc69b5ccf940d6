"""Tests of plant.hopf: Hopf point, Lyapunov coefficient, periodic branch."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.optimize import brentq

from plant.hopf import find_hopf_points, hopf_analysis, lyapunov_coefficient, with_param
from plant.limit_cycle import find_limit_cycle
from plant.linearize import linear_matrices
from plant.models import get_model
from plant.operating_point import OperatingPoint, find_steady_state
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel


@pytest.fixture(scope="module")
def c_rot_branch():
    p = BrakeParams()
    m = get_model("single", p)
    calls: list[tuple[float, float, str]] = []
    hr = hopf_analysis(m, p, "C_rot", 0.9, 2.0, n_branch=12, branch_to=1.0,
                       progress=lambda done, total, label="": calls.append(
                           (done, total, label)))
    hr.progress_calls = calls
    return m, p, hr


def test_branch_reports_progress_per_orbit(c_rot_branch):
    """plant/progress.py protocol: (done, total, label) once per target orbit."""
    calls = c_rot_branch[2].progress_calls
    assert [c[0] for c in calls] == list(range(1, 13))
    assert all(c[1] == 12 and c[2].startswith("C_rot = ") for c in calls)


def _hurwitz_border(m, p):
    """Root of the oscillatory (Hurwitz) criterion a2 a1 - a0 of the characteristic
    polynomial s^3 + a2 s^2 + a1 s + a0 along C_rot: an independent path to the border."""
    def crit(c):
        A = linear_matrices(m, find_steady_state(m, with_param(p, "C_rot", c))).A
        a = np.poly(A)
        return a[1] * a[2] - a[3]
    return brentq(crit, 1.2, 1.9, xtol=1e-14)


def test_hopf_point_is_the_linear_border(c_rot_branch):
    """docs/model_notes.md: the oscillatory criterion (4.17) changes sign near C_rot ~ 1.57 (thesis
    1.64); the Hopf point must coincide with it to 1e-6."""
    m, p, hr = c_rot_branch
    assert len(hr.points) == 1
    h = hr.points[0]
    assert h.value == pytest.approx(_hurwitz_border(m, p), abs=1e-6)
    assert h.value == pytest.approx(1.57, abs=0.01)
    assert h.crossing_speed < 0  # stiffer frame -> more stable


def test_hopf_is_supercritical(c_rot_branch):
    _, _, hr = c_rot_branch
    h = hr.points[0]
    assert h.lyapunov_coefficient < 0 and h.type == "supercritical"
    # the born cycle is stable
    assert all(b.stable for b in hr.branch)


def test_amplitude_grows_like_square_root(c_rot_branch):
    """Near a supercritical Hopf point, amplitude ~ sqrt(distance)."""
    _, _, hr = c_rot_branch
    h = hr.points[0]
    b0, b1 = hr.branch[0], hr.branch[1]
    d0, d1 = abs(b0.parameter - h.value), abs(b1.parameter - h.value)
    assert b1.amplitude / b0.amplitude == pytest.approx(np.sqrt(d1 / d0), rel=0.02)


def test_normal_form_predicts_first_orbit(c_rot_branch):
    """Amplitude of the first orbit vs r = sqrt(-beta / (omega l1)) of the normal form."""
    _, _, hr = c_rot_branch
    h = hr.points[0]
    b0 = hr.branch[0]
    beta = h.crossing_speed * (b0.parameter - h.value)
    r = np.sqrt(-beta / (2 * np.pi * h.frequency_hz * h.lyapunov_coefficient))
    assert b0.amplitude == pytest.approx(2 * r * abs(h.q[0]), rel=0.03)


def test_branch_meets_simulation_at_nominal(c_rot_branch):
    """The continued branch at C_rot = 1 meets the amplitude of the simulation from rest
    (within 2 %)."""
    m, p, hr = c_rot_branch
    assert hr.branch[-1].parameter == pytest.approx(1.0)
    _, res = find_limit_cycle(m, p, t_end=10.0)
    tail = res.window(9.0)
    assert hr.branch[-1].amplitude == pytest.approx(0.5 * np.ptp(tail["alpha"]), rel=0.02)
    assert 1 / hr.branch[-1].period == pytest.approx(25.35, abs=0.5)


def test_lyapunov_coefficient_of_the_normal_form():
    """Kuznetsov (3.20) on z' = (beta + i w) z + (a + i b) z |z|^2 in x, y coordinates:
    with <q, q> = 1 the first Lyapunov coefficient is 2 a / w."""
    a, b, w = -0.7, 0.4, 3.0
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u")
    pp = ca.SX.sym("p", 1)
    r2 = x[0] ** 2 + x[1] ** 2
    f = ca.vertcat(-w * x[1] + (a * x[0] - b * x[1]) * r2 + u,
                   w * x[0] + (b * x[0] + a * x[1]) * r2)
    m = SymbolicModel("nf", x, ca.vertcat(u), pp, f, {"x1": x[0]}, ("x1", "x2"), ("u",),
                      {}, ca.vertcat(0, 0))
    op = OperatingPoint("nf", np.zeros(2), np.zeros(1), np.zeros(1), BrakeParams(),
                        ("x1", "x2"))
    l1, om, _ = lyapunov_coefficient(m, op)
    assert om == pytest.approx(w)
    assert l1 == pytest.approx(2 * a / w, rel=1e-12)


def test_hopf_along_speed_is_the_critical_speed():
    """Fig. 4.4(e) analogue: along v with the mean fit (2.3), the single model has one
    Hopf point between 20 and 30 km/h."""
    p = BrakeParams(friction_law="fit")
    m = get_model("single", p)
    _, _, roots = find_hopf_points(m, p, "v", 1.0 / 3.6, 120 / 3.6, n_scan=30)
    assert len(roots) == 1
    assert 20.0 < roots[0][0] * 3.6 < 30.0


def test_bad_parameter_name():
    from plant.errors import ParameterError

    with pytest.raises(ParameterError, match="numeric parameter"):
        with_param(BrakeParams(), "friction_law", 1.0)
