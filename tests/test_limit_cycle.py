"""Tests of plant.limit_cycle: the Table 4.1 run settles into a stable limit cycle."""

from __future__ import annotations

import numpy as np
import pytest

from plant.limit_cycle import LimitCycleError, converge_orbit, find_limit_cycle
from plant.linearize import linear_matrices
from plant.models import get_model
from plant.operating_point import find_steady_state
from plant.params import BrakeParams


@pytest.fixture(scope="module")
def nominal():
    p = BrakeParams()
    m = get_model("single", p)
    lc, res = find_limit_cycle(m, p, t_end=10.0)  # docs/model_notes.md: simulate >= 8 s
    return m, p, lc, res


def test_converges_to_a_closed_orbit(nominal):
    lc = nominal[2]
    assert lc.residual < 1e-8
    xf = lc.x[-1]
    np.testing.assert_allclose(xf, lc.x0, atol=1e-8 * np.ptp(lc.x, axis=0).max())


def test_stable_limit_cycle_floquet(nominal):
    """Thesis 4.3.1 / Fig. 4.7(b): the trajectories approach a stable limit cycle."""
    _, _, lc, _ = nominal
    trivial = lc.floquet[np.argmin(np.abs(lc.floquet - 1))]
    assert abs(trivial - 1.0) < 1e-6  # shift along the orbit
    assert lc.stable
    assert np.all(np.abs(lc.nontrivial_multipliers) < 1.0)


def test_frequency_near_unstable_linear_pair(nominal):
    """docs/model_notes.md: the limit cycle lies near 25 Hz; the unstable linear pair at C_rot = 1
    is near 26 Hz (thesis 4.1). The nonlinear frequency stays within 5 % of it."""
    m, p, lc, _ = nominal
    A = linear_matrices(m, find_steady_state(m, p)).A
    ev = np.linalg.eigvals(A)
    pair = ev[(ev.imag > 0) & (ev.real > 0)]
    assert pair.size == 1
    f_lin = pair[0].imag / (2 * np.pi)
    assert 25.0 < f_lin < 27.0
    assert lc.frequency == pytest.approx(f_lin, rel=0.05)
    assert lc.frequency == pytest.approx(25.0, abs=1.0)


def test_phi_leads_alpha(nominal):
    """Thesis 4.3.1, Fig. 4.6: phi leads alpha in phase, so does F_R; F_A,y is nearly in
    phase with alpha (Fig. 4.6(e))."""
    _, _, lc, _ = nominal
    ph = lc.phase_deg()
    assert 0.0 < ph["phi"] < 180.0
    assert 0.0 < ph["F_R"] < 180.0
    assert abs(ph["F_Ay"]) < 10.0


def test_simulation_reaches_the_converged_amplitude(nominal):
    _, _, lc, res = nominal
    tail = res.window(res.t[-1] - 10 * lc.period)
    assert 0.5 * np.ptp(tail["alpha"]) == pytest.approx(lc.amplitude["alpha"], rel=1e-3)
    assert lc.mean["alpha"] == pytest.approx(np.mean(tail["alpha"]), rel=1e-2)


def test_tolerance_halving_changes_amplitude_little(nominal):
    """Tolerance study: halving rtol/atol changes the amplitudes by < 1e-7 (relative),
    the tolerance this module states for its amplitudes."""
    m, p, lc, _ = nominal
    lc2 = converge_orbit(m, p, lc.x0, lc.period, rtol=0.5e-10, atol=0.5e-12)
    for n in ("alpha", "omega", "phi", "F_B"):
        assert lc2.amplitude[n] == pytest.approx(lc.amplitude[n], rel=1e-7)
    assert lc2.period == pytest.approx(lc.period, rel=1e-8)


def test_stable_equilibrium_has_no_cycle():
    p = BrakeParams(C_rot=2.0)  # beyond the border 1.57 (docs/model_notes.md): stable
    m = get_model("single", p)
    with pytest.raises(LimitCycleError):
        find_limit_cycle(m, p, t_end=3.0)


def test_double_series_limit_cycle_is_asymmetric():
    """Series double model at C_rot = 1: the asymmetric mode dominates (thesis 4.4)."""
    p = BrakeParams()
    m = get_model("double-series", p)
    lc, _ = find_limit_cycle(m, p, t_end=8.0)
    assert lc.stable
    c_a, c_b = lc.harmonic("alpha_A"), lc.harmonic("alpha_B")
    assert abs(c_a + c_b) < 0.05 * abs(c_a)  # opposite phase in mirrored coordinates


def test_parallel_double_model_has_a_neutral_relative_phase():
    """With 2 c_x b^2 = c_rot the parallel double model is two uncoupled single models
    (docs/model_notes.md): same cycle as the single model, plus a neutral multiplier (relative
    phase of the two magnets)."""
    p = BrakeParams()
    m = get_model("double-parallel", p)
    lc, _ = find_limit_cycle(m, p, t_end=10.0)
    assert lc.neutral_multipliers == 1
    assert lc.amplitude["alpha_A"] == pytest.approx(0.02454, rel=1e-3)
    assert lc.frequency == pytest.approx(25.35, abs=0.05)
