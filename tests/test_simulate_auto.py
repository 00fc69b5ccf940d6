"""The default integrator ``method="auto"`` of plant.simulate: compiled RK4 where the
model is not stiff (spectral-radius safeguard), CVODES otherwise."""

from __future__ import annotations

import numpy as np
import pytest

from plant.models import get_model
from plant.params import BrakeParams
from plant.schedules import step
from plant.simulate import AUTO_RHO_H, Simulator, simulate


@pytest.fixture(scope="module")
def single():
    p = BrakeParams()
    return get_model("single", p), p


class _Sampled:
    """A sampled controller holding 100 V (every 2 ms)."""

    measurements = ("alpha",)
    sample_time = 0.002

    def reset(self) -> None:
        pass

    def __call__(self, t, y):
        return np.array([100.0])


def _err(x, ref):
    return float(np.max(np.abs(x - ref).max(axis=0) / np.ptp(ref, axis=0)))


def test_auto_runs_rk4_for_the_single_model_and_is_accurate(single):
    m, p = single
    kw = {"inputs": {"u_src": step(0.3, 0.0, 100.0)}, "dt_out": 5e-4}
    res = simulate(m, p, 2.0, **kw)
    assert res.info["method"] == "rk4" and res.info["h"] == 1e-4
    auto = res.info["auto"]
    assert auto["chosen"] == "rk4" and auto["rho_h_max"] <= AUTO_RHO_H
    ref = simulate(m, p, 2.0, method="cvodes", rtol=1e-12, atol=1e-14, **kw)
    old = simulate(m, p, 2.0, method="cvodes", **kw)
    assert _err(res.x, ref.x) < 1e-6
    assert _err(res.x, ref.x) < _err(old.x, ref.x)  # more accurate than CVODES at 1e-8


def test_auto_takes_cvodes_when_the_step_is_too_large_at_the_start(single):
    m, p = single
    res = simulate(m, p, 0.5, inputs={"u_src": step(0.1, 0.0, 100.0)}, h=0.01)
    assert res.info["method"] == "cvodes"
    assert res.info["auto"]["chosen"] == "cvodes" and res.info["auto"]["rho_h_start"] > 0.2


def test_auto_redoes_a_run_whose_jacobian_grows_past_the_limit(single):
    """rho = 149 1/s at rest and about 165 1/s on the limit cycle: h = 1.3 ms passes at
    the start (0.19) and fails later (0.21), so the run is redone with CVODES."""
    m, p = single
    kw = {"inputs": {"u_src": step(0.3, 0.0, 100.0)}, "dt_out": 1.3e-3}
    res = simulate(m, p, 3.0, h=1.3e-3, **kw)
    auto = res.info["auto"]
    assert auto["rho_h_start"] <= AUTO_RHO_H < auto["rho_h_max"]
    assert auto["chosen"] == "cvodes" and "rejected" in auto
    assert res.info["method"] == "cvodes" and "h" not in res.info
    ref = simulate(m, p, 3.0, method="cvodes", **kw)
    assert np.array_equal(res.x, ref.x)


def test_auto_uses_cvodes_in_closed_loop_and_keeps_its_setting(single):
    m, p = single
    sim = Simulator(m, p)
    ctrl = _Sampled()
    res = sim.run(0.2, controller=ctrl)
    assert res.info["method"].startswith("cvodes") and res.info["auto"]["chosen"] == "cvodes"
    assert sim.method == "auto"
    assert sim.run(0.2).info["method"] == "rk4"  # the next open-loop run decides anew


def test_braking_scenario_selects_the_integrator():
    from plant.scenarios import Scenario, run_braking
    from plant.units import kmh_to_ms

    kw = {"v0": kmh_to_ms(15.0), "decel": 5.0, "v_off": None}
    auto = run_braking("single", BrakeParams(), Scenario(**kw))
    cv = run_braking("single", BrakeParams(), Scenario(**kw, integrator="cvodes"))
    assert auto.sim.info["method"] == "rk4" and cv.sim.info["method"] == "cvodes"
    assert auto.metrics["F_B_eq"] == pytest.approx(cv.metrics["F_B_eq"], rel=1e-4)
