"""Campbell view, loop frequency responses, tabulated mu(v), measured-data comparison,
params template: each checked against an independent computation."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest
from typer.testing import CliRunner

from mtbctl.cli import app
from mtbctl.measured import compare_windows, load_measured
from mtbctl.params_template import params_template
from mtbctl.views import campbell_data, loop_frequency_data
from plant.errors import ParameterError
from plant.friction import mu_fit, mu_fit_slope
from plant.friction_table import MuTable
from plant.models import get_model
from plant.params import BrakeParams
from plant.presets import PRESETS, preset
from plant.stability import analyse

runner = CliRunner()


# --- params template -------------------------------------------------------------------
@pytest.mark.parametrize("name", list(PRESETS))
def test_template_loads_back_to_the_same_parameters(name):
    p = preset(name).with_overrides({"C_rot": 1.37, "a": 0.14})
    text = params_template(p, name)
    assert BrakeParams().with_overrides((), tomllib.loads(text)) == p
    for field in ("C_rot", "kappa", "e_z", "k_stop"):  # every field documented
        assert f"\n{field} = " in text or f"\n# {field} = " in text


def test_template_cli_and_mapping_overrides(tmp_path):
    res = runner.invoke(app, ["params", "--template", "--set", "C_rot=2.5"])
    assert res.exit_code == 0
    f = tmp_path / "my_brake.toml"
    f.write_text(res.output)
    assert BrakeParams().with_overrides((), f).C_rot == 2.5
    with pytest.raises(ParameterError, match="C_rt"):
        BrakeParams().with_overrides({"C_rt": 1.0})


# --- tabulated friction ----------------------------------------------------------------
def _fit_table(tmp_path, level="high"):
    v = np.arange(0.0, 160.1, 2.5)
    path = tmp_path / "mu.csv"
    path.write_text("v_kmh,mu\n" + "".join(f"{x:g},{mu_fit(x / 3.6, level):.12f}\n"
                                           for x in v))
    return path


def test_table_law_reproduces_the_fit_in_the_symbolic_model(tmp_path):
    """A table sampled from the high-level fit (2.3) gives the fit's eigenvalues at a
    speed between the samples (held-out level and speed), through AD of the spline."""
    path = _fit_table(tmp_path, "high")
    for model in ("single", "double-series"):
        v = 23.3 / 3.6
        ref_p = BrakeParams(friction_law="fit", mu_level="high", v=v)
        tab_p = BrakeParams(friction_law="table", mu_table=str(path), v=v)
        ref = [complex(e["re"], e["im"]) for e in analyse(get_model(model, ref_p),
                                                          ref_p).as_dict()["eigenvalues"]]
        tab = [complex(e["re"], e["im"]) for e in analyse(get_model(model, tab_p),
                                                          tab_p).as_dict()["eigenvalues"]]
        np.testing.assert_allclose(np.sort_complex(tab), np.sort_complex(ref), rtol=2e-4,
                                   atol=2e-3)


def test_table_slope_and_errors(tmp_path):
    t = MuTable.from_csv(_fit_table(tmp_path, "low"))
    v = np.linspace(1.0, 40.0, 17)
    np.testing.assert_allclose(t(v), mu_fit(v, "low"), rtol=1e-4)
    np.testing.assert_allclose(t.slope(v), mu_fit_slope(v, "low"), rtol=5e-3)
    bad = tmp_path / "bad.csv"
    bad.write_text("v_kmh,mu\n0,0.3\n10,0.2\n5,0.25\n20,0.1\n")
    with pytest.raises(ParameterError, match="increase"):
        MuTable.from_csv(bad)
    with pytest.raises(ParameterError, match="mu_table"):
        BrakeParams(friction_law="table")


# --- Campbell --------------------------------------------------------------------------
def test_campbell_matches_eig_at_each_speed():
    p = preset("thesis-ch5-lever4")
    d = campbell_data("four-magnet-lever", p, [8.0, 20.0, 60.0], ["original", "d3"])
    assert d["speeds_kmh"] == [8.0, 20.0, 60.0]
    org, d3 = d["designs"]["original"], d["designs"]["d3"]
    assert {"asym1", "asym2", "sym1"} <= set(org)
    ev = analyse(get_model("four-magnet-lever", p.replace(v=20 / 3.6)),
                 p.replace(v=20 / 3.6)).as_dict()["eigenvalues"]
    a2 = next(e for e in ev if e["label"] == "asym2" and e["im"] > 0)
    assert org["asym2"]["freq_hz"][1] == pytest.approx(a2["freq_hz"], rel=1e-9)
    assert org["asym2"]["damping_ratio"][1] == pytest.approx(a2["damping_ratio"], rel=1e-9)
    # Design 3 leaves the symmetric modes unchanged (structural fact, model notes)
    np.testing.assert_allclose(d3["sym1"]["freq_hz"], org["sym1"]["freq_hz"], rtol=1e-9)


def test_campbell_single_linear_law_follows_the_speed():
    d = campbell_data("single", preset("thesis-ch4"), [5.0, 20.0, 90.0])
    z = d["designs"]["original"]["oscillatory"]["damping_ratio"]
    assert len(set(np.round(z, 12))) == 3  # the speed changes the linearisation


# --- loop views ------------------------------------------------------------------------
def test_loop_sensitivity_is_consistent_with_the_margins():
    from controllers.linear_plant import linear_plant
    from controllers.observer import design_lqg

    lp = linear_plant("single", preset("thesis-ch4"), actuation="both")
    c = design_lqg(lp, "voltage")
    fr = loop_frequency_data(c, lp)["u_cmd"]
    # python-control's stability margin is min |1 + L| = 1 / max |S| on a fine grid
    assert 1 / fr["Ms"] == pytest.approx(c.design_info["margins"]["u_cmd"]["sm"], rel=0.02)
    S = 10 ** (np.asarray(fr["S_mag_db"]) / 20)
    T = 10 ** (np.asarray(fr["T_mag_db"]) / 20)
    L = np.asarray(fr["L_re"]) + 1j * np.asarray(fr["L_im"])
    np.testing.assert_allclose(S, 1 / np.abs(1 + L), rtol=1e-9)
    np.testing.assert_allclose(T, np.abs(L) / np.abs(1 + L), rtol=1e-9)


# --- measured data ---------------------------------------------------------------------
def test_compare_finds_a_known_difference(tmp_path):
    """A 'measurement' made from a simulation with the vibration scaled by 2 in one
    window is found 2x there and equal elsewhere; peak frequencies agree."""
    from plant.scenarios import Scenario, run_braking, vibration

    br = run_braking("single", BrakeParams(), Scenario(v0=30 / 3.6, decel=1.0,
                                                       v_off=None))
    r = br.sim
    v = r.params["v"] * 3.6
    fb = r["F_B"].copy()
    vib = vibration(r.t, fb)  # the plant's split into mean and oscillating part
    sel = (v >= 15) & (v < 20)
    fb[sel] += vib[sel]
    f = tmp_path / "meas.csv"
    f.write_text("t,F_B,v_kmh\n" + "".join(f"{a:.6f},{b:.6f},{c:.6f}\n"
                                         for a, b, c in zip(r.t, fb, v, strict=True)))
    meas = load_measured(f)
    cmp = compare_windows(meas, r, "F_B", width_kmh=5.0, t_start=br.t_on + 1.0)
    rows = {round(x["v_kmh"], 1): x for x in cmp["rows"]}
    assert rows[17.5]["rms_meas"] / rows[17.5]["rms_sim"] == pytest.approx(2.0, rel=0.1)
    assert rows[7.5]["rms_meas"] / rows[7.5]["rms_sim"] == pytest.approx(1.0, rel=0.02)
    for x in cmp["rows"]:
        assert x["peak_hz_meas"] == pytest.approx(x["peak_hz_sim"], abs=1.0)


def test_measured_file_errors(tmp_path):
    f = tmp_path / "m.csv"
    f.write_text("time,F_B\n0,1\n1,2\n")
    with pytest.raises(ParameterError, match="'t'"):
        load_measured(f)
    f.write_text("t,F_B\n0,1\n0.1,x\n0.2,3\n")
    with pytest.raises(ParameterError, match="row 3"):
        load_measured(f)


def test_train_steady_force_differs_from_the_harness_only_by_randomisation():
    """The env's F_B reference is the steady state of its episode's plant: the nominal
    plant's without domain randomisation (the harness value), else spread around it."""
    import gymnasium as gym

    import envs  # noqa: F401
    from plant.operating_point import find_steady_state

    p = preset("thesis-ch4")
    F_nom = find_steady_state(get_model("single", p), p).outputs["F_B"]
    fixed = gym.make("mtb/SingleVoltage-v0", randomize=())
    refs = [fixed.reset(seed=s)[1]["F_B_ref"] for s in range(3)]
    assert refs == pytest.approx([F_nom] * 3, rel=1e-6)
    rand = gym.make("mtb/SingleVoltage-v0")
    refs = np.array([rand.reset(seed=s)[1]["F_B_ref"] for s in range(6)])
    assert np.ptp(refs) > 0.02 * F_nom  # each episode brakes with its own steady force
    assert abs(refs.mean() / F_nom - 1) < 0.1
