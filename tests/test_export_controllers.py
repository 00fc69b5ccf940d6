"""Export of every controller kind of the evaluation table (washout, per-corner and
per-loop gains, LQG, scheduled gains, RL policies) as JSON / .mat / C header, and the
escaping of names in generated C (controllers/export.py, controllers/c_source.py)."""

from __future__ import annotations

import itertools
import json
import subprocess

import numpy as np
import pytest
from scipy.io import loadmat

from controllers.c_source import c_comment, c_double, c_ident, c_int, c_string
from controllers.catalogue import default_params, design_controller
from controllers.errors import DesignError
from controllers.export import (
    c_header_text,
    export_c,
    export_dict,
    export_json,
    export_mat,
    load_json,
)
from controllers.rl.export import ExportedPolicy
from controllers.rl.policy import PolicyController
from tests.c_program import CC, c_outputs
from tests.cli_run import run_cli

LEVER4 = "four-magnet-lever"


@pytest.fixture(scope="module")
def lever4():
    """Per-corner (individual pressure) designs on the four-magnet lever model."""
    p = default_params(LEVER4)
    out = {}
    for name in ("lqr-pressure", "lqr-pressure-hp", "lqg-pressure-hp", "lqr-pressure-pw"):
        c, lp, _ = design_controller(name, LEVER4, p, "brake-mean")
        out[name] = (c, lp)
    return out


def _policy_controller(n_stack: int = 3, post: str = "squash", seed: int = 0,
                       vecnorm: bool = True, hp_tau: float | None = None) -> PolicyController:
    """A policy commanding the four corner pressures of the lever model (random weights:
    the export must reproduce any network, trained or not)."""
    rng = np.random.default_rng(seed)
    meas = ["F_B_A", "F_B_B", "F_B_C", "F_B_D", "i_AD", "i_BC"]
    cmds = ["p_cmd_A", "p_cmd_B", "p_cmd_C", "p_cmd_D"]
    n_obs, n_act = len(meas) * n_stack, len(cmds)
    sizes = [n_obs, 16, 16, n_act]
    Ws = [rng.standard_normal((o, i)).astype(np.float32).astype(float) / np.sqrt(i)
          for i, o in itertools.pairwise(sizes)]
    bs = [0.1 * rng.standard_normal(o).astype(np.float32).astype(float) for o in sizes[1:]]
    meta = {
        "algo": "SAC", "env_id": "test", "env_kwargs": {}, "model": LEVER4,
        "actuator": "pressure-individual", "commands": cmds, "sample_time": 2e-3,
        "measurements": meas, "obs_offset": [3500.0, 3600.0, 3550.0, 3450.0, 6.0, 6.1],
        "obs_scale": [500.0, 510.0, 490.0, 505.0, 0.5, 0.55], "obs_clip": 10.0,
        "obs_stack": n_stack, "cmd_nom": [6.8e5] * 4, "cmd_span": [3.2e5] * 4,
        "cmd_limits": [0.0, 1e6], "input_names": ["u_cmd", *cmds],
        "u_nom": [120.0, 6.8e5, 6.8e5, 6.8e5, 6.8e5],
    }
    if hp_tau is not None:
        meta["obs_highpass_tau"] = hp_tau
    mean = var = None
    if vecnorm:
        mean = 0.1 * rng.standard_normal(n_obs)
        var = 0.5 + rng.random(n_obs)
    pol = ExportedPolicy(Ws, bs, ["tanh", "tanh", "identity"], post, -np.ones(n_act),
                         np.ones(n_act), mean, var, 1e-8, 10.0, meta)
    return PolicyController(pol)


def _recorded(ctrl, y_op, n: int = 40, seed: int = 1) -> np.ndarray:
    """A measurement record around ``y_op``: a growing 27.7 Hz oscillation plus noise,
    sampled at the controller's period (the shape of the frame's asym2 vibration)."""
    rng = np.random.default_rng(seed)
    y_op = np.asarray(y_op, float)
    t = np.arange(n) * (ctrl.sample_time or 1e-3)
    scale = np.where(np.abs(y_op) > 0, np.abs(y_op), 1e-3)
    osc = np.sin(2 * np.pi * 27.7 * t)[:, None] * np.exp(2.6 * t)[:, None]
    phase = rng.uniform(0, 1, y_op.size)
    return y_op + scale * (0.03 * osc * np.cos(phase) + 0.005 * rng.standard_normal(
        (n, y_op.size)) + 0.02)  # + a static offset the washout must remove


def _y_op(c, lp) -> np.ndarray:
    return np.array([lp.op.outputs[m] for m in c.measurements])


def _python_outputs(c, ys) -> np.ndarray:
    c.reset()
    return np.array([c(k * (c.sample_time or 1e-3), y) for k, y in enumerate(ys)])


def _c_outputs(c, ys, tmp_path, name="ctl") -> np.ndarray:
    export_c(c, tmp_path / f"{name}.h", name=name)
    return c_outputs(tmp_path / f"{name}.h", f"mtbctl_{name}", len(c.measurements),
                     len(c.input_names), ys)


def _round_trip(c, ys, tmp_path):
    path = export_json(c, tmp_path / "c.json")
    doc = json.loads(path.read_text())
    for k in ("plant", "design", "state_names", "input_names", "measurements", "units",
              "sample_time", "continuous", "software", "controller"):
        assert k in doc, k
    c2 = load_json(path)
    assert type(c2) is type(c) and c2.name == c.name
    assert tuple(c2.measurements) == tuple(c.measurements)
    np.testing.assert_array_equal(_python_outputs(c, ys), _python_outputs(c2, ys))
    return doc


@pytest.mark.parametrize("key", ["lqr-pressure", "lqr-pressure-hp", "lqg-pressure-hp",
                                 "lqr-pressure-pw"])
def test_per_corner_and_washout_round_trip(lever4, tmp_path, key):
    c, lp = lever4[key]
    ys = _recorded(c, _y_op(c, lp))
    doc = _round_trip(c, ys, tmp_path)
    assert doc["controller"]["input_names"][1:] == ["p_cmd_A", "p_cmd_B", "p_cmd_C", "p_cmd_D"]
    assert doc["units"]["p_cmd_A"] == "Pa"
    assert doc["operating_point"]["v_kmh"] == pytest.approx(20.0)
    if key.endswith("-pw"):  # washout on the offset-carrying states only
        assert doc["kind"] == "washout"
        assert {"omega_A", "p_cyl_A"} <= set(doc["controller"]["unfiltered"])
        assert not any(n.startswith("alpha") for n in doc["controller"]["unfiltered"])
    if key.endswith("-hp"):
        assert doc["kind"] == "washout" and doc["controller"]["tau"] == 0.05
        assert doc["controller"]["inner"]["kind"] in ("state_feedback", "lqg")
        # the washout removes the static offset: a constant record gives u_op after the
        # first sample, unlike the bare gains
        const = np.tile(ys[0], (5, 1))
        u = _python_outputs(c, const)
        np.testing.assert_allclose(u[1:], np.tile(u[0], (4, 1)), rtol=1e-12)


def test_policy_round_trip_and_mat(tmp_path):
    c = _policy_controller()
    ys = _recorded(c, c._offset)
    doc = _round_trip(c, ys, tmp_path)
    assert doc["kind"] == "policy" and doc["controller"]["commands"][0] == "p_cmd_A"
    assert doc["sample_time"] == 2e-3 and doc["continuous"] is False
    m = loadmat(export_mat(c, tmp_path / "p.mat"))
    for k, W in enumerate(c.policy.weights):
        np.testing.assert_array_equal(m[f"policy_weights_{k}"], W)
    meta = json.loads(str(m["metadata_json"][0]))
    assert meta["controller"]["policy"]["activations"] == ["tanh", "tanh", "identity"]


def test_policy_outputs_follow_the_network():
    """The controller applies nom + a * span on the commanded inputs only."""
    c = _policy_controller(n_stack=1, post="clip", vecnorm=False)
    y = c._offset * 1.01
    a = c.policy.forward(c.observation(y))
    u = c(0.0, y)
    np.testing.assert_allclose(u[1:], 6.8e5 + a * 3.2e5)
    assert u[0] == 120.0


def test_washout_mat(lever4, tmp_path):
    c, _ = lever4["lqr-pressure-hp"]
    m = loadmat(export_mat(c, tmp_path / "w.mat"))
    np.testing.assert_array_equal(m["inner_K"], c.controller.K)
    np.testing.assert_array_equal(m["y_op"].ravel(), c.y_op)
    assert m["tau"].item() == 0.05


@pytest.mark.skipif(CC is None, reason="no C compiler on this system")
@pytest.mark.parametrize("key", ["lqr-pressure", "lqr-pressure-hp", "lqg-pressure-hp",
                                 "lqr-pressure-pw"])
def test_c_header_per_corner_washout(lever4, tmp_path, key):
    c, lp = lever4[key]
    ys = _recorded(c, _y_op(c, lp))
    u_c = _c_outputs(c, ys, tmp_path)
    np.testing.assert_allclose(u_c, _python_outputs(c, ys), rtol=1e-12, atol=1e-9)


@pytest.mark.skipif(CC is None, reason="no C compiler on this system")
@pytest.mark.parametrize("post,n_stack,vecnorm,hp_tau",
                         [("squash", 3, True, None), ("clip", 1, False, None),
                          ("unscale", 2, False, None), ("clip", 3, False, 0.05)])
def test_c_header_policy(tmp_path, post, n_stack, vecnorm, hp_tau):
    c = _policy_controller(n_stack, post, vecnorm=vecnorm, hp_tau=hp_tau)
    # a static offset on top of the record: a washout policy must not see it
    ys = _recorded(c, c._offset * (1.0 if hp_tau is None else 1.05))
    u_c = _c_outputs(c, ys, tmp_path)
    u_py = _python_outputs(c, ys)
    # float MLP in both (numpy float32 vs C float: summation order differs)
    np.testing.assert_allclose(u_c, u_py, rtol=0, atol=1e-5 * 3.2e5)
    assert np.ptp(u_py[:, 1]) > 1e3  # the record drives the policy


@pytest.mark.slow
@pytest.mark.skipif(CC is None, reason="no C compiler on this system")
def test_frame_per_loop_d3_washout(tmp_path):
    """Design 3 with one converter per loop and the voltage LQR behind the washout (the
    best model-based row of the four-magnet table): JSON, .mat and C agree."""
    c, lp, _ = design_controller("lqr-voltage-hp", "four-magnet", default_params("four-magnet"),
                                 "frame-brake-ez045", design="d3", loop_sources=True)
    ys = _recorded(c, _y_op(c, lp), n=20)
    doc = _round_trip(c, ys, tmp_path)
    assert doc["plant"]["design"] == "d3"
    assert [c.input_names[i] for i in c.controlled] == ["u_cmd_AB", "u_cmd_CD"]
    u_c = _c_outputs(c, ys, tmp_path)
    np.testing.assert_allclose(u_c, _python_outputs(c, ys), rtol=1e-11, atol=1e-8)


# --- injection -----------------------------------------------------------------------

EVIL = ['x */ int evil(void) { return 1; } /* ',
        'a"\n#include <stdlib.h>\nstatic int evil = 1; //',
        'trigraph ??/\n*/ int evil; /*', "q\\\"\r\n*/\x00 \u00e9\u2028"]


@pytest.mark.parametrize("text", EVIL)
def test_c_text_helpers(text):
    com = c_comment(text)
    assert "*/" not in com and "/*" not in com and "??" not in com
    assert all(0x20 <= ord(ch) < 0x7F for ch in com)
    lit = c_string(text)
    inner = lit[1:-1]
    assert lit[0] == lit[-1] == '"' and '"' not in inner.replace('\\"', "")
    assert "\n" not in lit and "?" not in inner
    ident = c_ident(text)
    assert ident.replace("_", "a").isalnum() and not ident[0].isdigit()
    with pytest.raises(DesignError):
        c_double(text)
    for bad in (float("nan"), float("inf"), "1); evil(", True, None):
        with pytest.raises(DesignError):
            c_double(bad)
    for bad in (1.5, "0", True, float("nan")):
        with pytest.raises(DesignError):
            c_int(bad)


@pytest.mark.skipif(CC is None, reason="no C compiler on this system")
@pytest.mark.parametrize("text", EVIL)
def test_crafted_names_do_not_inject(lever4, tmp_path, text):
    """Names with */, quotes, newlines, trigraphs and NUL in the controller name, the
    signal names and the plant metadata compile to a header that defines nothing but
    the controller, and whose string constants hold exactly the names."""
    c, _ = lever4["lqr-pressure-hp"]
    doc = export_dict(c)
    doc["name"] = doc["controller"]["name"] = text
    doc["controller"]["inner"]["name"] = text
    doc["controller"]["input_names"] = doc["controller"]["inner"]["input_names"] = [
        f"{text}{k}" for k in range(len(c.input_names))]
    doc["controller"]["measurements"] = [f"{text}m{k}" for k in range(len(c.measurements))]
    doc["controller"]["inner"]["measurements"] = doc["controller"]["measurements"]
    doc["design"]["plant"] = {"model": text, "preset": text}
    (tmp_path / "evil.json").write_text(json.dumps(doc))
    evil = load_json(tmp_path / "evil.json")
    hdr = c_header_text(evil, name=text)
    path = tmp_path / "e.h"
    path.write_text(hdr)
    ident = c_ident(text)
    ny, nu = len(c.measurements), len(c.input_names)
    prog = tmp_path / "p.c"
    prog.write_text(f"""#include <stdio.h>
#include "e.h"
int main(void) {{
    mtbctl_{ident}_state s; double y[{ny}] = {{0}}, u[{nu}];
    mtbctl_{ident}_reset(&s);
    mtbctl_{ident}_update(&s, y, u);
    printf("[%s]", MTBCTL_{ident.upper()}_NAME);
    printf("[%s]", mtbctl_{ident}_input_names[0]);
    printf("[%s]", mtbctl_{ident}_measurement_names[1]);
    return 0;
}}
""")
    exe = tmp_path / "p"
    r = subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-o", str(exe),
                        str(prog), "-lm"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # only the controller's symbols exist: no function or variable named evil
    nm = subprocess.run(["nm", str(exe)], capture_output=True, text=True)
    if nm.returncode == 0:
        symbols = {line.split()[-1] for line in nm.stdout.splitlines() if line.split()}
        assert "evil" not in symbols and "main" in symbols
    out = subprocess.run([str(exe)], capture_output=True, check=True).stdout

    def as_c(s: str) -> bytes:  # a C string ends at its first NUL
        return s.encode("utf-8").split(b"\x00")[0]

    assert out == b"[" + as_c(text) + b"][" + as_c(f"{text}0") + b"][" + as_c(f"{text}m1") + b"]"


def test_policy_header_escapes_metadata(tmp_path):
    c = _policy_controller(n_stack=1)
    c.policy.meta["algo"] = "PPO */ int evil; /*"
    c.policy.meta["env_id"] = "x\n#define EVIL 1"
    path = c.policy.to_c_header(tmp_path / "p.h", prefix="p */ x")
    text = path.read_text()
    assert "EVIL" not in text.replace("define EVIL", "") and "\n#define EVIL" not in text
    assert text.count("*/") == text.count("/*")


def test_loaded_policy_is_validated(tmp_path):
    c = _policy_controller(n_stack=1)
    doc = export_dict(c)
    doc["controller"]["policy"]["activations"] = ["tanh", "tanh"]  # 2 for 3 layers
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="activations"):
        load_json(tmp_path / "bad.json")
    doc["controller"]["policy"]["activations"] = ["tanh", "tanh", "identity"]
    doc["controller"]["policy"]["post"] = "mystery"
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="post"):
        load_json(tmp_path / "bad.json")


def test_cli_exports_evaluate_names_and_policies(tmp_path, capsys):
    out = tmp_path / "w.json"
    assert run_cli(["export", "-c", "lqr-pressure-hp", "--model", LEVER4, "--scenario",
                 "brake-mean", "--out", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["kind"] == "washout"
    assert type(load_json(out)).__name__ == "Washout"
    # a passive design has no gains; an unknown name is refused: exit 2, no file
    for bad in ("design-d3", "lqr-nothing"):
        assert run_cli(["export", "-c", bad, "--model", LEVER4, "--out",
                     str(tmp_path / "x.h")]) == 2
    assert not (tmp_path / "x.h").exists()
    c = _policy_controller(n_stack=2)
    c.policy.save(tmp_path / "pol")
    assert run_cli(["export", "--policy", str(tmp_path / "pol" / "policy.json"), "--out",
                 str(tmp_path / "p.h"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["kind"] == "policy"
    assert "mtbctl_rl_sac_update" in (tmp_path / "p.h").read_text()
