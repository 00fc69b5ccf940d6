"""The braking-force demand of the frame braking scenarios (controllers/evaluation.py)."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.catalogue import actuation_for, default_params
from controllers.evaluation import _frame_steady_forces
from controllers.linear_plant import build_plant, linear_plant
from controllers.scenarios import scenario_by_name
from plant.errors import SteadyStateError
from plant.scenarios import scenario_params
from plant.units import kmh_to_ms


@pytest.mark.slow
def test_frame_demand_is_continued_from_20_kmh_down_to_the_end_speed():
    """A cold steady-state solve at 3 km/h fails on the frame; continued in the speed
    from 20 km/h (halving steps at a contact change) every grid speed is solved, the
    values at the grid speeds a cold solve does reach agree with it, and the steady
    force falls with the speed (the friction fit falls)."""
    sc = scenario_by_name("frame-brake-ez045")
    p = scenario_params(default_params("four-magnet"), sc)
    model = build_plant("four-magnet", p, actuation_for("four-magnet"))
    with pytest.raises(SteadyStateError):
        linear_plant(model, p.replace(v=kmh_to_ms(3.0)))
    grid = np.linspace(sc.v_end, sc.initial_speed(p), 8)
    F = np.array(_frame_steady_forces(model, p, grid))
    assert np.all(np.isfinite(F)) and np.all(np.diff(F) < 0)
    cold = linear_plant(model, p.replace(v=float(grid[2]))).op.outputs["F_B"]
    assert F[2] == pytest.approx(cold, rel=1e-3)


@pytest.mark.slow
def test_sampled_closed_loop_on_the_fixed_step_scheme_equals_cvodes():
    """Simulator(method="trapezoidal") with a sampled controller: one sample at a time
    by plant.fixed_step (substep h), the scheduled speed at the substep ends; on the
    single magnet braking with a voltage LQR it follows CVODES to the scheme's
    second-order error, and a continuous law is refused."""
    from controllers.evaluation import evaluate

    runs = {m: evaluate("lqr-voltage", "brake-mean", "single", speed_range=False,
                        integrator=m) for m in ("cvodes", "trapezoidal")}
    a, b = runs["cvodes"], runs["trapezoidal"]
    assert a.sim.t.shape == b.sim.t.shape
    err = np.abs(a.sim["F_B"] - b.sim["F_B"]).max() / np.abs(a.sim["F_B"]).max()
    assert err < 1e-3
    assert b.metrics["F_B_vib_rms"] == pytest.approx(a.metrics["F_B_vib_rms"], rel=0.02)
    assert b.metrics["F_B_eq"] == pytest.approx(a.metrics["F_B_eq"], rel=1e-4)
    from plant.errors import ModelError
    from plant.simulate import Simulator

    class Continuous:
        measurements: tuple[str, ...] = ()
        sample_time = None

        def reset(self):
            pass

        def __call__(self, t, y):
            return np.array([100.0])

    from plant.actuation import actuated_model
    from plant.models import get_model
    from plant.presets import preset

    prm = preset("thesis-ch4")
    m = actuated_model(get_model("single", prm), "voltage")
    with pytest.raises(ModelError, match="sampled controller"):
        Simulator(m, prm, method="trapezoidal").run(0.01, controller=Continuous())
