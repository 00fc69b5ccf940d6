"""Actuators and sensors composed onto the lever models (plant/actuators.py, sensors.py)."""

from __future__ import annotations

import numpy as np
import pytest

from plant.actuation import actuate, actuated_model, input_limits, nominal_input
from plant.actuator_bases import individual_base
from plant.actuators import PneumaticCylinder, VoltageSupply
from plant.errors import ModelError, ParameterError
from plant.linearize import linearize
from plant.models import get_model
from plant.operating_point import find_steady_state
from plant.params import BrakeParams
from plant.presets import preset
from plant.sensors import MeasuredController, Sensor, SensorSet, add_sensor_outputs
from plant.symbolic import pack_params
from plant.units import BAR

P4 = BrakeParams()  # Table 4.1


@pytest.fixture(scope="module")
def single():
    return get_model("single", P4)


def test_names_and_steady_state_equal_base(single):
    m = actuated_model(single, "both")
    assert m.state_names == ("alpha", "omega", "phi", "u_conv", "p_cyl")
    assert m.input_names == ("u_cmd", "p_cmd")
    u0 = nominal_input(m, P4)
    # F_cyl = 0 N (Table 4.1) needs the spring force 1080 N / 0.006 m^2 = 1.8 bar.
    assert u0[1] == pytest.approx(1.8 * BAR, rel=1e-12)
    op = find_steady_state(m, P4, u=u0)
    op_b = find_steady_state(single, P4)
    np.testing.assert_allclose(op.x[:3], op_b.x, rtol=1e-10, atol=1e-14)
    assert op.state("u_conv") == pytest.approx(100.0)
    assert op.outputs["F_B"] == pytest.approx(op_b.outputs["F_B"], rel=1e-10)


def test_base_equations_untouched_by_substitution(single):
    """The actuated right-hand side is the base one with u_src -> u_conv, F_cyl -> (2.1)."""
    cyl = PneumaticCylinder()
    m = actuate(single, VoltageSupply(), cyl)
    rng = np.random.default_rng(1)
    for _ in range(5):
        xb = np.array([0.01, 2.0, 0.006]) * (1 + 0.3 * rng.standard_normal(3))
        u_conv, p_cyl = 90.0, 5.0 * BAR
        f_act = m.rhs(np.r_[xb, u_conv, p_cyl], [u_conv, p_cyl], pack_params(P4))
        pb = pack_params(P4.replace(F_cyl=float(cyl.force(p_cyl))))
        f_base = single.rhs(xb, [u_conv], pb)
        np.testing.assert_allclose(f_act[:3], f_base, rtol=1e-13)


def test_cylinder_force_default_table_5_1():
    """(2.1) with the defaults: 6.8 bar (Fig. 2.4(b)) gives F_cyl = 3000 N (Table 5.1)."""
    cyl = PneumaticCylinder()
    assert cyl.force(6.8 * BAR) == pytest.approx(3000.0, rel=1e-12)
    m = actuated_model(get_model("single", preset("thesis-ch5")), "both")
    assert nominal_input(m, preset("thesis-ch5"))[1] == pytest.approx(6.8 * BAR)


def test_linearisation_sees_lag_and_pade(single):
    sup = VoltageSupply(T_conv=2e-3, T_delay=4e-3)
    m = actuate(single, sup, None)
    assert m.state_names[-2:] == ("u_pade", "u_conv")
    op = find_steady_state(m, P4, u=nominal_input(m, P4))
    ss = linearize(m, op)
    ev = np.sort(np.linalg.eigvals(ss.A).real)
    # Pade pole -2/T_delay = -500, converter lag -1/T_conv = -500: a double pole.
    assert np.sum(np.isclose(ev, -500.0, rtol=1e-6)) == 2
    # Pade zero: the DC gain from u_cmd to u_conv is 1, the initial response is -1/T_conv.
    B = np.asarray(ss.B).ravel()
    assert B[-1] == pytest.approx(-1.0 / sup.T_conv)


def test_limits_clip_command_and_rate(single):
    m = actuated_model(single, "both", sensors=False)
    p = pack_params(P4)
    x = np.r_[0.0071, 0.0, 0.006, 100.0, 1.8 * BAR]
    f_hi = m.rhs(x, [500.0, 1.8 * BAR], p)
    f_max = m.rhs(x, [180.0, 1.8 * BAR], p)
    assert f_hi[3] == pytest.approx(f_max[3]) == pytest.approx((180.0 - 100.0) / 1e-3)
    assert m.rhs(x, [-50.0, 1.8 * BAR], p)[3] == pytest.approx(-100.0 / 1e-3)
    # Rate limit 50 bar/s, pressure limit 10 bar.
    assert m.rhs(x, [100.0, 40 * BAR], p)[4] == pytest.approx(50 * BAR)
    lo, hi = input_limits(m)
    np.testing.assert_allclose(hi, [180.0, 10 * BAR])
    np.testing.assert_allclose(lo, [0.0, 0.0])


def test_individual_cylinders_double_series():
    base = individual_base("double-series", P4)
    m = actuated_model(base, "both-individual")
    assert m.input_names == ("u_cmd", "p_cmd_A", "p_cmd_B")
    assert m.state_names[-3:] == ("u_conv", "p_cyl_A", "p_cyl_B")
    op = find_steady_state(m, P4, u=nominal_input(m, P4))
    op_b = find_steady_state(get_model("double-series", P4), P4)
    np.testing.assert_allclose(op.x[:6], op_b.x, rtol=1e-10, atol=1e-14)
    with pytest.raises(ModelError, match="per-magnet"):
        actuated_model(get_model("double-series", P4), "both-individual")


def test_bad_actuator_input(single):
    with pytest.raises(ParameterError, match="u_max"):
        VoltageSupply(u_max=-1.0)
    with pytest.raises(ParameterError, match="T_p"):
        PneumaticCylinder(T_p=0.0)
    m = actuated_model(single, "voltage")
    with pytest.raises(ParameterError, match="inside"):
        nominal_input(m, P4.replace(u_src=200.0))
    with pytest.raises(ModelError, match="actuation"):
        actuated_model(single, "hydraulic")
    with pytest.raises(ParameterError, match="pressure"):
        PneumaticCylinder().pressure_for_force(1e6)


def test_sensor_outputs(single):
    m = add_sensor_outputs(single)
    p = pack_params(P4)
    x = np.array([0.01, 1.5, 0.006])
    y = m.output_values(x, [100.0], p)
    assert y["M_bend"] == pytest.approx(P4.c_rot * 0.01)
    assert y["acc_y"] == pytest.approx(P4.l * m.rhs(x, [100.0], p)[1])
    assert y["v_vcl"] == pytest.approx(P4.v)
    assert y["alpha"] == 0.01  # states are outputs too


def test_sensor_set_noise_sampling_quantisation():
    s = SensorSet([Sensor("i", 0.1, sample_time=0.01, resolution=0.05), "F_B"], seed=3)
    y1 = [s.measure(t, np.array([10.0, 2900.0])) for t in np.arange(0, 0.05, 0.001)]
    s.reset()
    y2 = [s.measure(t, np.array([10.0, 2900.0])) for t in np.arange(0, 0.05, 0.001)]
    np.testing.assert_array_equal(y1, y2)  # seeded
    i_vals = np.array(y1)[:, 0]
    assert np.allclose(np.round(i_vals / 0.05) * 0.05, i_vals)  # quantised
    assert len(np.unique(i_vals[:10])) == 1  # held over one 10 ms sample
    big = SensorSet(["F_B"], seed=0)
    vals = np.array([big.measure(k, np.array([0.0]))[0] for k in range(4000)])
    assert vals.std() == pytest.approx(10.0, rel=0.05)  # default force noise 10 N


def test_measured_controller_wraps():
    class Probe:
        measurements = ("i",)
        sample_time = 1e-3

        def reset(self):
            self.seen = []

        def __call__(self, t, y):
            self.seen.append(float(y[0]))
            return np.array([100.0])

    c = MeasuredController(Probe(), {"i": 0.5}, seed=1)
    c.reset()
    for k in range(200):
        c(k * 1e-3, np.array([10.0]))
    assert np.std(c.controller.seen) == pytest.approx(0.5, rel=0.15)
    with pytest.raises(ModelError, match="expects"):
        MeasuredController(Probe(), SensorSet(["F_B"]))
