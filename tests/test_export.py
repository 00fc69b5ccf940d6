"""Gain export/import (controllers/export.py) and the control CLI commands."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.io import loadmat

from controllers.baselines import design_virtual_damper
from controllers.errors import DesignError
from controllers.export import (
    export_c,
    export_controller,
    export_json,
    export_mat,
    load_json,
)
from controllers.linear_plant import linear_plant
from controllers.lqr import design_lqr
from controllers.observer import design_lqg
from controllers.scheduling import design_scheduled
from controllers.washout import Washout
from plant.params import BrakeParams
from tests.c_program import CC, c_outputs
from tests.cli_run import run_cli

P4 = BrakeParams()


@pytest.fixture(scope="module")
def controllers():
    lp = linear_plant("single", P4, actuation="both")
    fit = P4.replace(friction_law="fit", v_eps=0.05)
    return lp, {
        "lqr": design_lqr(lp, "both", sample_time=1e-3),
        "lqr-ct": design_lqr(lp, "voltage"),
        "lqg": design_lqg(lp, "voltage"),
        "damper": design_virtual_damper(lp),
        "scheduled": design_scheduled(lp.model, fit, v_grid_kmh=(5, 20, 40)),
        "scheduled-hp": _scheduled_hp(lp, fit),
    }


def _scheduled_hp(lp, fit):
    """A scheduled LQR behind a washout (the speed passes unfiltered)."""
    c = design_scheduled(lp.model, fit, v_grid_kmh=(5, 20, 40))
    return Washout(c, c.measurement_op(np.append(lp.op.x, lp.params.v)), tau=0.02)


def _test_vectors(ctrl, lp, n=6, seed=0):
    rng = np.random.default_rng(seed)
    base = []
    for name in ctrl.measurements:
        base.append(5.0 if name == "v_vcl" else lp.op.outputs[name])
    base = np.array(base)
    ys = [base * (1 + 0.02 * rng.standard_normal(base.size)) for _ in range(n)]
    if ctrl.measurements[-1] == "v_vcl":
        ys[2][-1] = 12.0  # between grid speeds
    return ys


@pytest.mark.parametrize("key", ["lqr", "lqr-ct", "lqg", "damper", "scheduled",
                                 "scheduled-hp"])
def test_json_round_trip_exact(controllers, tmp_path, key):
    lp, cs = controllers
    c = cs[key]
    path = export_json(c, tmp_path / "c.json")
    doc = json.loads(path.read_text())
    for k in ("plant", "design", "state_names", "input_names", "measurements", "units",
              "sample_time", "continuous", "software", "controller"):
        assert k in doc
    assert doc["continuous"] == (c.sample_time is None)
    assert isinstance(doc["design"]["closed_loop_eigenvalues"][0], dict)
    c2 = load_json(path)
    assert type(c2) is type(c) and c2.measurements == c.measurements
    ys = _test_vectors(c, lp)
    c.reset()
    c2.reset()
    for y in ys:
        np.testing.assert_array_equal(c(0.0, y), c2(0.0, y))


def test_mat_loads_with_scipy(controllers, tmp_path):
    _, cs = controllers
    c = cs["lqg"]
    path = export_mat(c, tmp_path / "c.mat")
    m = loadmat(path)
    np.testing.assert_array_equal(m["K"], c.K)
    np.testing.assert_array_equal(m["kalman_M"], c.kalman.M)
    meta = json.loads(str(m["metadata_json"][0]))
    assert meta["kind"] == "lqg"


@pytest.mark.skipif(CC is None, reason="no C compiler")
@pytest.mark.parametrize("key", ["lqr", "lqg", "damper", "scheduled", "scheduled-hp"])
def test_c_header_compiles_and_matches(controllers, tmp_path, key):
    lp, cs = controllers
    c = cs[key]
    export_c(c, tmp_path / "ctl.h", name="ctl")
    ys = _test_vectors(c, lp)
    u_c = c_outputs(tmp_path / "ctl.h", "mtbctl_ctl", len(c.measurements),
                    len(c.input_names), ys)
    c.reset()
    u_py = np.array([c(0.0, y) for y in ys])
    np.testing.assert_allclose(u_c, u_py, rtol=1e-12, atol=1e-9)


def test_refuse_overwrite_and_bad_format(controllers, tmp_path):
    _, cs = controllers
    c = cs["lqr"]
    p = export_json(c, tmp_path / "a.json")
    before = p.read_text()
    with pytest.raises(FileExistsError):
        export_json(c, p)
    export_json(cs["lqg"], p, force=True)
    assert p.read_text() != before
    with pytest.raises(DesignError, match="format"):
        export_controller(c, tmp_path / "a.txt")
    with pytest.raises(DesignError, match=r"\.h"):
        export_c(c, tmp_path / "a.c")
    assert sorted(f.name for f in tmp_path.iterdir()) == ["a.json"]  # no partial files
    with pytest.raises(DesignError, match="does not exist"):
        load_json(tmp_path / "missing.json")


def test_cli_design_export_json(tmp_path, capsys):
    assert run_cli(["design", "lqg", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("K", "L", "closed_loop_eigenvalues", "input_names", "state_names"):
        assert k in d
    assert set(d["closed_loop_eigenvalues"][0]) == {"re", "im"}
    assert max(e["re"] for e in d["closed_loop_eigenvalues"]) < 0
    out = tmp_path / "k.h"
    assert run_cli(["export", "--controller", "lqr", "--format", "c", "--out", str(out),
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["written"] == str(out)
    assert run_cli(["export", "--controller", "lqr", "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err


def test_cli_bad_input_exit_2(capsys):
    assert run_cli(["design", "lqr", "--model", "double-series", "--inputs", "voltage"]) == 2
    assert "not controllable" in capsys.readouterr().err.replace("\n", " ")
    assert run_cli(["evaluate", "--controller", "lqr-voltage", "--scenario", "moon"]) == 2
    assert "scenario 'moon' is unknown" in capsys.readouterr().err.replace("\n", " ")


def test_cli_evaluate_json(capsys):
    assert run_cli(["evaluate", "-c", "lqr-voltage", "--scenario", "nominal", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    run = d["runs"][0]
    assert run["controller"] == "lqr-voltage" and run["scenario"] == "nominal"
    for k in ("F_B_vib_rms", "F_B_vib_pp", "F_B_eq", "stop_contact_lost_s",
              "stopping_distance_m", "u_rms", "saturated_s"):
        assert isinstance(run["metrics"][k], float)
        assert isinstance(run["baseline"][k], float)
    assert run["metrics"]["F_B_vib_rms"] < run["baseline"]["F_B_vib_rms"]
