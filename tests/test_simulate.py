"""Tests of plant.simulate and plant.schedules (integration engine, closed loop, files)."""

from __future__ import annotations

import numpy as np
import pytest

from plant.errors import ModelError, ParameterError
from plant.linearize import linearize
from plant.models import get_model
from plant.operating_point import find_steady_state
from plant.params import BrakeParams
from plant.schedules import Schedule, ramp_to_zero, step
from plant.simulate import Event, Simulator, simulate


@pytest.fixture(scope="module")
def single():
    p = BrakeParams()
    return get_model("single", p), p


def test_schedule_numeric_and_symbolic_agree():
    import casadi as ca

    t = ca.SX.sym("t")
    for s in (step(0.3, 0.0, 100.0), ramp_to_zero(10.0, 2.0, 0.5),
              Schedule((0.0, 1.0, 2.0), (1.0, 3.0, 2.0), kind="linear")):
        f = ca.Function("f", [t], [s.expr(t)])
        for tt in (-1.0, 0.0, 0.29, 0.3, 0.7, 1.0, 1.5, 5.0, 7.0):
            assert float(f(tt)) == pytest.approx(float(s(tt)), abs=1e-12)


def test_schedule_rejects_bad_tables():
    with pytest.raises(ParameterError, match="strictly increasing"):
        Schedule((0.0, 0.0), (1.0, 2.0))
    with pytest.raises(ParameterError, match="as many values"):
        Schedule((0.0, 1.0), (1.0,))
    with pytest.raises(ParameterError, match="decel"):
        ramp_to_zero(10.0, 0.0)


def test_cvodes_matches_scipy_lsoda(single):
    """The integrator choice: CVODES and scipy LSODA (casadi f, J) agree."""
    m, p = single
    kw = dict(inputs={"u_src": step(0.3, 0.0, 100.0)}, rtol=1e-9, atol=1e-11, dt_out=1e-3)
    a = simulate(m, p, 1.0, **kw)
    b = simulate(m, p, 1.0, method="LSODA", **kw)
    assert a.t.shape == b.t.shape
    err = np.abs(a.x - b.x).max(axis=0) / np.abs(a.x).max(axis=0)
    assert np.all(err < 2e-6), err


def test_voltage_step_starts_from_rest(single):
    """Fig. 4.5: nothing moves before the step at 0.3 s; after it the flux builds up."""
    m, p = single
    r = simulate(m, p, 0.6, inputs={"u_src": step(0.3, 0.0, 100.0)})
    before = r.t < 0.3
    assert np.all(r.x[before] == 0.0)
    assert np.all(r["u_src"][before] == 0.0) and np.all(r["u_src"][~before] == 100.0)
    # phi -> N u / (R_el R_m) = 300 * 100 / (10 * R_m(0)) ~ 5.3e-3 Wb (nominal steady flux)
    op = find_steady_state(m, p)
    assert r["phi"][-1] == pytest.approx(op.state("phi"), rel=0.05)


def test_small_step_matches_linear_model():
    """Near a stable equilibrium (C_rot = 2 > 1.57) the nonlinear response to a small
    voltage step equals the step response of the AD linearisation."""
    import control

    p = BrakeParams(C_rot=2.0)
    m = get_model("single", p)
    op = find_steady_state(m, p)
    du = 0.02  # 0.02 % of u_src: second-order terms ~ du^2 stay below 1e-3 of the response
    r = simulate(m, p, 0.6, x0=op.x, inputs={"u_src": step(0.0, p.u_src, p.u_src + du)},
                 dt_out=1e-3, rtol=1e-10, atol=1e-13)
    sys = linearize(m, op, outputs=["F_B", "F_Ay", "i"])
    lin = control.forced_response(sys, T=r.t, U=np.full(r.t.size, du), X0=np.zeros(3),
                                  return_x=True)
    for k, name in enumerate(m.state_names):
        dev = r[name] - op.x[k]
        assert np.max(np.abs(dev - lin.states[k])) < 2e-3 * np.max(np.abs(dev)), name
    for k, name in enumerate(["F_B", "F_Ay", "i"]):
        dev = r[name] - op.outputs[name]
        assert np.max(np.abs(dev - lin.outputs[k])) < 2e-3 * np.max(np.abs(dev)), name


class _Hold:
    """A sampled controller that applies the thesis' voltage step itself."""

    measurements = ("alpha", "omega")
    sample_time = 1e-3

    def __init__(self):
        self.calls = 0

    def reset(self):
        self.calls = 0

    def __call__(self, t, y):
        self.calls += 1
        assert y.shape == (2,)
        return np.array([100.0 if t >= 0.3 - 1e-9 else 0.0])


def test_sampled_controller_zero_order_hold(single):
    m, p = single
    ctrl = _Hold()
    a = simulate(m, p, 1.0, controller=ctrl, dt_out=1e-3)
    b = simulate(m, p, 1.0, inputs={"u_src": step(0.3, 0.0, 100.0)}, dt_out=1e-3)
    assert ctrl.calls == 1000
    # one CVODES restart per sample: agreement to 1e-4 of each state's range
    scale = np.abs(b.x).max(axis=0)
    assert np.all(np.abs(a.x[-1] - b.x[-1]) < 1e-4 * scale)


def test_continuous_controller_and_feedthrough_check(single):
    m, p = single

    class Feedback:
        measurements = ("omega",)
        sample_time = None

        def reset(self):
            pass

        def __call__(self, t, y):
            return np.array([100.0 - 5.0 * y[0]])

    r = simulate(m, p, 0.2, controller=Feedback(), dt_out=1e-3)
    np.testing.assert_allclose(r["u_src"], 100.0 - 5.0 * r["omega"], atol=1e-9)

    class Bad(Feedback):
        measurements = ("i",)  # the coil current feeds through u_src

    with pytest.raises(ModelError, match="feed through"):
        simulate(m, p, 0.1, controller=Bad())


def test_events_are_located(single):
    m, p = single
    ev = Event("alpha_up", lambda t, x, y: x[0] - 1e-3, terminal=True, direction=1)
    r = simulate(m, p, 2.0, inputs={"u_src": step(0.3, 0.0, 100.0)}, events=[ev])
    assert r.events and r.events[0][0] == "alpha_up"
    assert r.t[-1] == pytest.approx(r.events[0][1])
    assert r["alpha"][-1] == pytest.approx(1e-3, abs=1e-9)


def test_parameter_schedule_changes_speed():
    p = BrakeParams(friction_law="fit", v_eps=0.05)
    m = get_model("single", p)
    prof = ramp_to_zero(10.0, 2.0)
    r = simulate(m, p, 6.0, inputs={"u_src": step(0.3, 0.0, 100.0)},
                 param_schedules={"v": prof}, dt_out=1e-2)
    np.testing.assert_allclose(r["v"], prof(r.t))
    # mu follows the fit (2.3) at the sliding speed: larger at lower speed (Fig. 2.3)
    assert r["mu"][r.t > 4.5].mean() > r["mu"][(r.t > 0.5) & (r.t < 1.0)].mean()


def test_results_save_atomically(tmp_path, single):
    m, p = single
    r = simulate(m, p, 0.05, dt_out=1e-3)
    csv = r.save_csv(tmp_path / "a" / "run.csv")
    npz = r.save_npz(tmp_path / "run.npz")
    head = csv.read_text().splitlines()[0]
    assert head.startswith("t [s],alpha [rad],omega [rad/s],phi [Wb],u_src [V],F_B [N]")
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 1], r["alpha"], rtol=1e-9, atol=1e-15)
    z = np.load(npz)
    assert list(z["names"][:4]) == ["t", "alpha", "omega", "phi"]
    assert not [f for f in tmp_path.rglob(".*")]  # no temporary files left


def test_bad_arguments(single):
    m, p = single
    with pytest.raises(ModelError, match="integration method"):
        Simulator(m, p, method="euler")
    with pytest.raises(ParameterError, match="tolerances"):
        Simulator(m, p, rtol=0.0)
    with pytest.raises(ParameterError, match="x0 has"):
        simulate(m, p, 0.1, x0=np.zeros(2))
    with pytest.raises(ParameterError, match="cannot be scheduled"):
        Simulator(m, p, param_schedules={"speed": ramp_to_zero(1.0, 1.0)})
    with pytest.raises(KeyError, match="available"):
        simulate(m, p, 0.01)["nope"]


def test_constant_input_controller_is_the_open_loop(single):
    """plant.control_protocol.ConstantInput through the closed-loop path equals the
    open loop with the same voltage."""
    from plant.control_protocol import ConstantInput

    m, p = single
    a = simulate(m, p, 0.3, controller=ConstantInput([100.0]), dt_out=1e-3)
    b = simulate(m, p, 0.3, inputs={"u_src": 100.0}, dt_out=1e-3)
    scale = np.abs(b.x).max(axis=0)
    assert np.all(np.abs(a.x - b.x).max(axis=0) < 1e-5 * scale)
