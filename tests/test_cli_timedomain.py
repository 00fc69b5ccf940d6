"""CLI tests of the time-domain commands: stable JSON keys, files, errors."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from mtbctl.cli import app

runner = CliRunner()


def _json(args):
    r = runner.invoke(app, [*args, "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


def test_simulate_json_and_files(tmp_path):
    d = _json(["simulate", "--t-end", "1.0", "--out", str(tmp_path),
               "--plot", str(tmp_path / "sim.png")])
    assert d["model"] == "single" and d["n_samples"] == 2001
    assert set(d["final_state"]) == {"alpha", "omega", "phi"}
    for key in ("csv", "npz", "plot"):
        assert (tmp_path / d["files"][key].split("/")[-1]).exists()


def test_limitcycle_json_keys():
    d = _json(["limitcycle", "--t-end", "8"])
    for key in ("frequency_hz", "period_s", "amplitude", "mean", "phase_deg",
                "floquet_multipliers"):
        assert key in d
    assert d["frequency_hz"] == pytest.approx(25.35, abs=0.5)  # docs/model_notes.md: near 25 Hz
    assert d["phase_deg"]["alpha"] == pytest.approx(0.0, abs=1e-9)
    assert d["phase_deg"]["phi"] > 0
    assert len(d["floquet_multipliers"]) == 3


def test_energy_json_keys(tmp_path):
    d = _json(["energy", "--t-end", "8", "--plot", str(tmp_path / "e.png")])
    assert set(d["balances"]) == {"mechanical", "magnetic", "electrical", "total"}
    for key in ("E_mech_B", "E_mech_R", "E_mech_diss", "E_mech_ls", "E_mag_eddy",
                "E_el_coil", "E_el_src", "E_el_R"):
        assert key in d["terms"]
    assert d["period_s"] > 0
    assert (tmp_path / "e.png").exists()


def test_hopf_json_keys():
    d = _json(["hopf", "--param", "C_rot", "--range", "1.2", "1.8", "--n-scan", "7",
               "--n-branch", "2"])
    (pt,) = d["points"]
    assert set(pt) >= {"value", "frequency_hz", "lyapunov_coefficient", "type"}
    assert pt["type"] == "supercritical"
    # two requested orbits, plus the ones inserted where the step had to be halved
    assert len(d["branch"]) >= 2
    assert d["branch"][-1]["parameter"] == pytest.approx(1.2)
    assert set(d["branch"][0]) >= {"parameter", "amplitude", "period", "stable"}


def test_brake_json(tmp_path):
    d = _json(["brake", "--v0-kmh", "40", "--decel", "2", "--out", str(tmp_path)])
    assert 20 < d["critical_speed_kmh"] < 30
    assert d["metrics"]["F_B_eq"] > 0
    assert (tmp_path / "braking.json").exists()


def test_bad_input_exit_code():
    from mtbctl.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["hopf", "--param", "friction_law", "--range", "0", "1", "--json"])
    assert exc.value.code == 2


def test_brake_user_profile(tmp_path):
    prof = tmp_path / "v.csv"
    prof.write_text("# t (s), v (km/h)\n0,30\n2,30\n10,0\n")
    d = _json(["brake", "--profile", str(prof), "--v-off-kmh", "0"])
    assert d["t_off_s"] is None
    # distance to standstill on the profile: 30 km/h for 1.7 s, then a ramp over 8 s
    assert d["profile_distance_m"] == pytest.approx(30 / 3.6 * (1.7 + 4.0), rel=1e-3)


def test_brake_refuses_multi_contact_model(capsys):
    """The four-magnet frame model's stops must start closed in its steady state; the
    from-rest braking scenario refuses it (exit 2, ModelError) before simulating and
    points to the frame manoeuvre, instead of crashing after a long run."""
    from mtbctl.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["brake", "--model", "four-magnet", "--v0-kmh", "20", "--decel", "5"])
    assert exc.value.code == 2
    err = " ".join(capsys.readouterr().err.split())
    assert "multi-contact model 'four-magnet'" in err
    assert "braking_manoeuvre" in err and "mtbctl designs" in err
