"""The one Newton module (plant.newton): fallbacks that do not miss an existing root."""

import numpy as np
import pytest

import plant.newton as newton
from plant.models import get_model
from plant.newton import NewtonResult, damped_newton, parameter_continuation
from plant.operating_point import find_steady_state
from plant.presets import preset
from plant.symbolic import PARAM_NAMES, pack_params

SPEEDS_KMH = (3.0, 4.0, 5.0, 5.5, 8.0)


@pytest.fixture(scope="module")
def d2():
    p = preset("thesis-ch5-lever4")
    return get_model("four-magnet-lever", p, "d2"), p


def _branch(model, params, kmh):
    """The branch followed down from 15 km/h in small speed steps (independent path)."""
    u = np.atleast_1d(params.u_src)
    p_hi = pack_params(params.replace(v=15 / 3.6))
    r = damped_newton(model, np.asarray(model.guess_fn(u, p_hi)).ravel(), u, p_hi)
    assert r.converged
    x, ok, _ = parameter_continuation(lambda xs, pp: damped_newton(model, xs, u, pp),
                                      r.x, p_hi, pack_params(params.replace(v=kmh / 3.6)),
                                      ds0=0.02, ds_max=0.05)
    assert ok
    return x


@pytest.mark.parametrize("kmh", SPEEDS_KMH)
def test_d2_lever4_low_speed_steady_states_are_found(d2, kmh):
    m, p = d2
    op = find_steady_state(m, p.replace(v=kmh / 3.6))
    np.testing.assert_allclose(op.x, _branch(m, p, kmh), rtol=1e-8, atol=1e-12)
    assert 8e-3 < op.x[0] < 1.1e-2  # alpha, e.g. 9.44e-3 at 5 km/h


def test_speed_continuation_alone_finds_them(d2, monkeypatch):
    """With the homotopy switched off the speed continuation from a faster solved
    neighbour finds the same root."""
    m, p = d2
    monkeypatch.setattr(newton, "newton_homotopy",
                        lambda model, x0, u, pp, polish=None, **k: NewtonResult(
                            np.asarray(x0), 0, False, np.inf))
    u = np.atleast_1d(p.u_src)
    pk = pack_params(p.replace(v=5 / 3.6))
    x0 = np.asarray(m.guess_fn(u, pk)).ravel()
    r, how = newton.solve_with_fallbacks(m, x0, u, pk,
                                         lambda xs, uu, pp: damped_newton(m, xs, uu, pp))
    assert how == "speed" and r.converged
    np.testing.assert_allclose(r.x, _branch(m, p, 5.0), rtol=1e-8, atol=1e-12)


def test_plain_newton_misses_them(d2):
    """The regression itself: Newton from the centred guess fails at 5 km/h."""
    m, p = d2
    u = np.atleast_1d(p.u_src)
    pk = pack_params(p.replace(v=5 / 3.6))
    r = damped_newton(m, np.asarray(m.guess_fn(u, pk)).ravel(), u, pk)
    assert not r.converged
    assert PARAM_NAMES.index("v") >= 0
