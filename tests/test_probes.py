"""Regression tests for cases that are not in the shipped examples: other parameter sets,
other speeds, e_z and friction levels, and bad inputs found by probing the command line and
the library (each test names the probe it guards)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from plant.errors import ModelError, ParameterError, SteadyStateError
from plant.models import get_model
from plant.presets import preset
from plant.scenarios import Scenario, run_braking
from plant.simulate import Simulator
from plant.units import kmh_to_ms

from .cli_run import run_cli


# --- standstill without friction regularisation ------------------------------------------
@pytest.mark.parametrize("name", ["single", "double-series"])
def test_steady_state_at_standstill_without_v_eps_names_the_cause(name):
    p = preset("thesis-ch4").replace(v=0.0)
    with pytest.raises(SteadyStateError, match=r"v = 0 km/h with v_eps = 0 .*v_eps=0\.05"):
        from plant.operating_point import find_steady_state

        find_steady_state(get_model(name, p), p)


def test_standstill_with_regularisation_still_has_a_steady_state():
    from plant.operating_point import find_steady_state

    p = preset("thesis-ch4").replace(v=0.0, v_eps=0.05)
    op = find_steady_state(get_model("single", p), p)
    assert np.all(np.isfinite(op.x))


def test_simulation_reaching_standstill_without_v_eps_is_refused():
    p = preset("thesis-ch4").replace(v=0.0)
    sim = Simulator(get_model("single", p), p, method="cvodes")
    with pytest.raises(ParameterError, match="v reaches 0 m/s with v_eps = 0"):
        sim.run(0.01)
    # a speed schedule that reaches 0 inside the run is refused too; one that ends
    # before standstill is not
    from plant.schedules import ramp_to_zero

    ramp = {"v": ramp_to_zero(1.0, 1.0)}  # 1 m/s to 0 at 1 s
    p1 = p.replace(v=1.0)
    sim = Simulator(get_model("single", p1), p1, param_schedules=ramp, method="cvodes")
    with pytest.raises(ParameterError, match=r"speed schedule v\(t\) reaches 0"):
        sim.run(1.5)
    res = sim.run(0.05, dt_out=1e-2)
    assert np.all(np.isfinite(res.x))


# --- size of a run ------------------------------------------------------------------------
def test_simulation_output_size_is_checked_before_work():
    p = preset("thesis-ch4")
    sim = Simulator(get_model("single", p), p)
    with pytest.raises(ParameterError, match="output samples would need about"):
        sim.run(1e7, dt_out=1e-4)


def test_brake_from_an_absurd_speed_is_refused_by_name(capsys):
    assert run_cli(["brake", "--v0-kmh", "1e6"]) == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "--v0-kmh 1e+06 / --decel 1" in err and "GB" in err


# --- braking runs whose brake is never on -------------------------------------------------
@pytest.mark.parametrize(("v0_kmh", "decel", "t_on"), [(5.0, 0.5, 0.3), (60.0, 100.0, 0.3),
                                                         (10.0, 1.0, 100.0)])
def test_brake_never_on_says_why(v0_kmh, decel, t_on):
    sc = Scenario(v0=kmh_to_ms(v0_kmh), decel=decel, t_on=t_on)
    with pytest.raises(ParameterError, match=r"never be on: at the activation t_on = .* "
                                             r"km/h, not above the deactivation speed "
                                             r"v_off = 10 km/h"):
        run_braking("single", preset("thesis-ch4"), sc)


# --- criteria that a model does not have --------------------------------------------------
def test_coefficient_criteria_are_refused_for_the_frame_before_work():
    from plant.sweep import check_criterion

    m = get_model("four-magnet", preset("thesis-ch5-frame"))
    for crit in ("oscillatory", "monotone", "a22"):
        with pytest.raises(ModelError, match="max-re, mode:"):
            check_criterion(m, crit)
    check_criterion(m, "max-re")
    # the lever models keep them
    check_criterion(get_model("four-magnet-lever", preset("thesis-ch5-lever4")), "oscillatory")


# --- limit cycles of the multi-contact frame ----------------------------------------------
def test_limit_cycle_of_the_frame_is_refused_at_once():
    from plant.limit_cycle import find_limit_cycle

    p = preset("thesis-ch5-frame")
    with pytest.raises(ModelError, match="modes --sweep"):
        find_limit_cycle(get_model("four-magnet", p), p)


# --- stability maps with points without a steady state ------------------------------------
def test_map_points_without_steady_state_are_not_reported_unstable(tmp_path, capsys):
    code = run_cli(["map", "--x", "v", "--x-range", "0", "10", "--nx", "3", "--y", "C_rot",
                    "--y-range", "1", "2", "--ny", "2", "--json", "--out", str(tmp_path)])
    assert code == 0
    d = json.loads(capsys.readouterr().out)
    assert d["n_failed"] == 2
    assert [row[0] for row in d["stable"]] == [None, None]  # v = 0, v_eps = 0
    assert d["stable"][1][1:] == [True, True] and d["stable"][0][1:] == [False, False]
    assert d["stable_fraction"] == 0.5
    rows = (tmp_path / "map.csv").read_text().splitlines()
    assert rows[1].startswith("0,1,nan,") and rows[1].endswith(",")


# --- frame sweeps along speed -------------------------------------------------------------
def test_designs_table_continues_through_contact_changes(capsys):
    """15 -> 10 km/h in one step lands beyond a contact change of the original design;
    the table continues along speed like the library's sweeps (step halving)."""
    code = run_cli(["designs", "--designs", "original", "--speeds-kmh", "15,10", "--json"])
    assert code == 0, capsys.readouterr().err
    rows = json.loads(capsys.readouterr().out)["designs"]["original"]
    assert [r["speed_kmh"] for r in rows] == [15.0, 10.0]
    assert all(np.isfinite(r["re_asym2"]) for r in rows)


def test_frame_steady_state_failure_names_the_operating_point():
    from plant.frame.steady import frame_steady_state

    p = preset("thesis-ch5-frame").replace(v=kmh_to_ms(20.0), e_z=2e-3)
    with pytest.raises(SteadyStateError, match=r"at v = 20 km/h, e_z = 2 mm, mu mean .*"
                                               r"above about 1\.5 mm"):
        frame_steady_state(get_model("four-magnet", p), p)


def test_export_file_without_a_format_suffix_is_named(tmp_path):
    from controllers.errors import DesignError
    from controllers.export import export_controller

    with pytest.raises(DesignError, match=r"'\.txt' names no format; use \.json, \.mat"):
        export_controller(object(), tmp_path / "gains.txt")
    assert list(tmp_path.iterdir()) == []


# --- overrides a model does not use -------------------------------------------------------
def test_used_params_follow_the_equations():
    lever4 = get_model("four-magnet-lever", preset("thesis-ch5-lever4"))
    assert {"C_rot", "c_rot0", "e_z", "mu_G"}.isdisjoint(lever4.used_params)
    assert {"m_MG", "a", "l", "G", "R_m0", "kappa", "v"} <= lever4.used_params
    single = get_model("single", preset("thesis-ch4"))
    assert {"C_rot", "c_rot0", "mu_G", "k_mu"} <= single.used_params
    assert "e_z" not in single.used_params


def test_override_without_effect_is_warned(capsys):
    assert run_cli(["eig", "--model", "four-magnet-lever", "--set", "C_rot=2", "--json"]) == 0
    err = " ".join(capsys.readouterr().err.split())
    assert "model 'four-magnet-lever' does not use C_rot (set to 2.0)" in err
    assert run_cli(["eig", "--set", "C_rot=2", "--json"]) == 0
    assert "does not use" not in capsys.readouterr().err


# --- environments ---------------------------------------------------------------------------
def test_env_refuses_a_constant_window_at_standstill():
    from envs.config import EnvConfig

    with pytest.raises(ParameterError, match="speed_kmh = 0.0 km/h must be > 0"):
        EnvConfig.from_kwargs({"speed_kmh": 0.0})


def test_env_randomize_range_must_stay_inside_the_field_range():
    from envs.config import EnvConfig

    with pytest.raises(ParameterError, match=r"randomize\['C_rot'\] = \(-1.0, 2.0\): "
                                             r"parameter 'C_rot' = -1.0"):
        EnvConfig.from_kwargs({"randomize": (("C_rot", -1.0, 2.0),)})
    with pytest.raises(ParameterError, match=r"randomize\['kappa'\].*\[0, 1\]"):
        EnvConfig.from_kwargs({"randomize": {"kappa": (0.5, 1.5)}})
    EnvConfig.from_kwargs({"randomize": (("C_rot", 0.5, 2.0),)})


# --- episode steady states on the compiled path ----------------------------------------------
@pytest.mark.parametrize("kwargs", [{"model": "single"},
                                    {"model": "four-magnet-lever",
                                     "actuator": "pressure-individual"}])
def test_env_steady_solve_equals_the_plant_newton(kwargs):
    """The episode steady state runs plant.newton.damped_newton on the compiled right-hand
    side and Jacobian (PlantSetup.newton_eval): the same iterates as newton_solve on the
    model's casadi functions, bit for bit."""
    from envs.config import EnvConfig, plant_setup
    from plant.operating_point import newton_solve

    s = plant_setup(EnvConfig.from_kwargs(kwargs))
    rng = np.random.default_rng(1)
    for _ in range(5):
        x0 = s.op.x * (1 + 1e-2 * rng.standard_normal(s.op.x.size))
        x_new, ok = s.steady_solve(x0, s.p_nom)
        x_old, _, ok_old = newton_solve(s.model, x0, s.u_nom, s.p_nom)
        assert ok and ok_old
        np.testing.assert_array_equal(x_new, x_old)


def test_design_warns_about_an_override_without_effect(capsys):
    assert run_cli(["design", "lqr", "--set", "e_z=0.001", "--json"]) == 0
    err = " ".join(capsys.readouterr().err.split())
    assert "does not use e_z (set to 0.001)" in err
