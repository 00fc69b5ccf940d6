"""Error layer, validation, atomic writes, limit-cycle acceptance, study safety."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import typer.main
from click.testing import CliRunner

from controllers.errors import DesignError
from envs.errors import ActionError
from mtbctl.cli import app
from mtbctl.study.errors import StudyError
from plant import atomic_io
from plant.errors import (
    InputFileError,
    LimitCycleError,
    ModelError,
    MtbError,
    OutputPathError,
    ParameterError,
    SimulationError,
    SteadyStateError,
)
from plant.validation import check_count, check_finite, check_interval, check_memory

_COMMAND = typer.main.get_command(app)


def _cli(args, cwd: Path):
    here = os.getcwd()
    os.chdir(cwd)
    try:
        return CliRunner().invoke(_COMMAND, [str(a) for a in args])
    finally:
        os.chdir(here)


# --- one error layer --------------------------------------------------------------------
@pytest.mark.parametrize("cls", [ParameterError, ModelError, SteadyStateError,
                                 LimitCycleError, SimulationError, InputFileError,
                                 OutputPathError, ActionError, DesignError, StudyError])
def test_every_project_error_has_the_one_base(cls):
    assert issubclass(cls, MtbError)


def test_limit_cycle_error_is_the_plant_one():
    import plant.limit_cycle as lc

    assert lc.LimitCycleError is LimitCycleError


def test_simulation_error_names_time_and_state():
    exc = SimulationError("cvodes failed", 0.31, {"alpha": 5.0, "omega": float("nan")})
    text = str(exc)
    assert "t = 0.31 s" in text and "alpha = 5" in text and "omega = nan" in text


def test_unknown_choice_names_what_value_and_choices():
    from plant.errors import unknown_choice

    exc = unknown_choice("--preset", "nope", ("a", "b"), error=ParameterError)
    assert isinstance(exc, ParameterError)
    assert str(exc) == "--preset 'nope' is unknown; expected one of a, b"
    several = unknown_choice("--section", ["x", "y"], {"s1": 1, "s2": 2}, extra=" or none")
    assert isinstance(several, ModelError)
    assert str(several) == "--section 'x', 'y' is unknown; expected one of s1, s2 or none"


def test_the_unknown_name_message_is_written_once():
    """Every registry lookup raises through plant.errors.unknown_choice; no module writes
    the message itself."""
    root = Path(__file__).resolve().parents[1]
    offenders = []
    for path in root.glob("*/**/*.py"):
        if "tests" in path.parts or path.parts[-2:] == ("plant", "errors.py"):
            continue
        if "is unknown; expected" in path.read_text(encoding="utf-8"):
            offenders.append(str(path.relative_to(root)))
    assert offenders == []


# --- validation helpers -----------------------------------------------------------------
def test_validation_messages_keep_the_users_units():
    with pytest.raises(ParameterError, match=r"--speed-kmh = -5 km/h must be >= 0 km/h"):
        check_finite("--speed-kmh", -5.0, "km/h", lo=0.0)
    with pytest.raises(ParameterError, match="finite"):
        check_finite("--t-end", math.inf, "s")
    with pytest.raises(ParameterError, match="whole number"):
        check_count("--n", 2.5)
    with pytest.raises(ParameterError, match="LO < HI"):
        check_interval("--range", 2.0, 1.0)
    with pytest.raises(ParameterError, match="GB"):
        check_memory("--nx", 1e12)
    check_memory("--nx", 1e3)


# --- one JSON encoder, one atomic write --------------------------------------------------
def test_one_json_encoder_writes_strict_json():
    from dataclasses import dataclass

    @dataclass
    class D:
        a: float

    text = atomic_io.dumps_json({"x": [np.nan, np.inf, 1.0], "c": 1 + 2j, "d": D(np.inf),
                                 "n": np.float64(-np.inf), "p": Path("a/b")})
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict {c}"))
    assert data == {"x": [None, None, 1.0], "c": {"re": 1.0, "im": 2.0}, "d": {"a": None},
                    "n": None, "p": "a/b"}


def test_controller_export_uses_the_one_encoder():
    from controllers import export

    assert export._jsonable({"gm": float("inf"), "result": object()}) == {"gm": None}


def test_only_one_atomic_write_module():
    root = Path(__file__).resolve().parents[1]
    assert not (root / "mtbctl" / "io.py").exists()
    assert not (root / "controllers" / "rl" / "files.py").exists()
    offenders = []
    for path in root.glob("*/**/*.py"):
        if path.parts[-2:] == ("plant", "atomic_io.py") or "tests" in path.parts:
            continue
        text = path.read_text(encoding="utf-8")
        if "os.replace(" in text and "compiled" not in path.name:
            offenders.append(str(path.relative_to(root)))
    assert offenders == []


def test_atomic_write_refuses_without_overwrite_and_cleans_temporaries(tmp_path):
    target = tmp_path / "sub" / "out.json"
    atomic_io.atomic_write_json(target, {"a": 1})
    with atomic_io.overwrite_policy(False):
        with pytest.raises(OutputPathError, match="exists; pass --force"):
            atomic_io.atomic_write_json(target, {"a": 2})
    assert json.loads(target.read_text()) == {"a": 1}
    # a temporary file of a dead process is removed by the next write
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True).stdout.strip()
    stale = tmp_path / "sub" / f".out.json.{dead}.abc{atomic_io.TMP_SUFFIX}"
    stale.write_text("partial")
    mine = tmp_path / "sub" / f".out.json.{os.getpid()}.xyz{atomic_io.TMP_SUFFIX}"
    mine.write_text("in progress")
    atomic_io.atomic_write_json(target, {"a": 3})
    assert not stale.exists() and mine.exists()


def test_failed_write_leaves_no_new_folder(tmp_path):
    target = tmp_path / "a" / "b" / "fig.png"
    with pytest.raises(RuntimeError):
        with atomic_io.atomic_target(target):
            raise RuntimeError("crash while writing")
    assert not (tmp_path / "a").exists()


def test_folder_and_file_confusions_are_output_path_errors(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(OutputPathError, match="is a folder"):
        atomic_io.atomic_write_text(tmp_path, "x")
    with pytest.raises(OutputPathError, match="is a file, not a folder"):
        atomic_io.atomic_write_text(tmp_path / "f" / "g.txt", "x")


# --- the overwrite rule on the command line ------------------------------------------------
def test_cli_refuses_to_replace_outputs_without_force(tmp_path):
    out = tmp_path / "o"
    assert _cli(["eig", "--out", out], tmp_path).exit_code == 0
    first = (out / "eig.json").read_text()
    res = _cli(["eig", "--out", out, "--set", "C_rot=1.3"], tmp_path)
    assert res.exit_code == 2 and "--force" in res.output
    assert (out / "eig.json").read_text() == first
    assert _cli(["eig", "--out", out, "--set", "C_rot=1.3", "--force"], tmp_path
                ).exit_code == 0
    assert (out / "eig.json").read_text() != first
    png = tmp_path / "roots.png"
    png.write_bytes(b"user's picture")
    res = _cli(["eig", "--plot", png], tmp_path)
    assert res.exit_code == 2 and "roots.png" in res.output
    assert png.read_bytes() == b"user's picture"


_STUDY = """[study]
name = "{name}"
preset = "thesis-ch4"
models = ["single"]
analyses = ["eig"]
chunk_size = 1

[grid]
C_rot = [1.0, 1.2]

[report]
title = "t"
bars = ["eig.max_re"]
"""


def test_study_report_keeps_files_it_did_not_write(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(_STUDY.format(name="keep"))
    out = tmp_path / "run"
    res = _cli(["study", "run", study, "--out", out, "--workers", "0", "--quiet",
                "--no-report"], tmp_path)
    assert res.exit_code == 0, res.output
    rep = tmp_path / "rep"
    (rep / "figures").mkdir(parents=True)
    user_png = rep / "figures" / "my-own.png"
    user_png.write_bytes(b"keep me")
    res = _cli(["study", "report", out, "--out", rep], tmp_path)
    assert res.exit_code == 0, res.output
    res = _cli(["study", "report", out, "--out", rep], tmp_path)  # rebuild its own files
    assert res.exit_code == 0, res.output
    assert user_png.read_bytes() == b"keep me"
    (rep / "notes.md").write_text("mine")
    res = _cli(["study", "report", out, "--out", rep], tmp_path)
    assert res.exit_code == 0 and (rep / "notes.md").read_text() == "mine"


@pytest.mark.parametrize("name", ["../../escaped", "/tmp/absolute-study", "a/b", "..", ""])
def test_study_names_cannot_leave_the_studies_folder(tmp_path, name):
    from mtbctl.study.spec import parse_study

    with pytest.raises(StudyError, match="name"):
        parse_study(_STUDY.format(name=name))
    study = tmp_path / "s.toml"
    study.write_text(_STUDY.format(name=name))
    work = tmp_path / "work"
    work.mkdir()
    res = _cli(["study", "run", study, "--workers", "0", "--quiet"], work)
    assert res.exit_code == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml", "work"]
    assert list(work.iterdir()) == []


def test_study_options_nan_fail_the_check():
    from mtbctl.study.spec import parse_study

    text = _STUDY.format(name="x").replace('analyses = ["eig"]', 'analyses = ["limit_cycle"]')
    with pytest.raises(StudyError, match=r"t_end.*nan"):
        parse_study(text + "\n[options.limit_cycle]\nt_end = nan\n")
    with pytest.raises(StudyError, match=r"t_end"):
        parse_study(text + "\n[options.limit_cycle]\nt_end = 0.0\n")


# --- loaded files are validated completely -------------------------------------------------
def test_policy_with_missing_activation_or_unknown_post_is_refused():
    from controllers.rl.export import ExportedPolicy

    W = [np.zeros((4, 3)), np.zeros((4, 4)), np.zeros((1, 4))]
    b = [np.zeros(4), np.zeros(4), np.zeros(1)]
    lo, hi = np.array([-1.0]), np.array([1.0])
    ExportedPolicy(W, b, ["tanh", "tanh", "identity"], "clip", lo, hi)
    with pytest.raises(ModelError, match="2 activations"):
        ExportedPolicy(W, b, ["tanh", "identity"], "clip", lo, hi)
    with pytest.raises(ModelError, match="post"):
        ExportedPolicy(W, b, ["tanh", "tanh", "identity"], "sigmoid", lo, hi)
    with pytest.raises(ModelError, match="inputs"):
        ExportedPolicy([W[0], np.zeros((4, 5)), W[2]], b, ["tanh"] * 3, "clip", lo, hi)


def test_shipped_policies_still_load():
    import json

    from controllers.rl.export import load_policy
    from controllers.rl.residual import FORMAT, load_residual

    root = Path(__file__).resolve().parents[1] / "controllers" / "rl" / "policies"
    paths = sorted(root.glob("*/policy.json"))
    assert paths
    for p in paths:
        if json.loads(p.read_text()).get("format") == FORMAT:
            load_residual(p)  # a residual policy around the washout LQR
        else:
            load_policy(p)


def test_foreign_sqlite_is_never_modified(tmp_path):
    import sqlite3

    from mtbctl.study.spec import parse_study
    from mtbctl.study.store import StudyStore

    db = tmp_path / "study.sqlite"
    con = sqlite3.connect(db)
    con.execute("CREATE TABLE music (title TEXT)")
    con.commit()
    con.close()
    before = db.read_bytes()
    with pytest.raises(StudyError, match="something else"):
        StudyStore.open_for_run(tmp_path, parse_study(_STUDY.format(name="x")))
    with pytest.raises(StudyError, match="not a study store"):
        StudyStore.open_existing(tmp_path)
    assert db.read_bytes() == before


# --- limit cycles ---------------------------------------------------------------------------
def test_check_orbit_needs_the_trivial_multiplier_and_an_amplitude():
    from plant.limit_cycle import check_orbit

    t = np.linspace(0, 2 * np.pi, 101)
    X = np.c_[0.01 + 1e-3 * np.sin(t), 1e-3 * np.cos(t)]
    check_orbit(X, np.array([1.0 + 1e-7, 0.3]), 1e-10, 1e-12)
    with pytest.raises(LimitCycleError, match="trivial Floquet multiplier"):
        check_orbit(X, np.array([0.9, 0.3]), 1e-10, 1e-12)
    with pytest.raises(LimitCycleError, match="amplitude"):
        check_orbit(0.01 + 1e-14 * X, np.array([1.0, 0.3]), 1e-10, 1e-12)


def test_stable_equilibrium_has_no_limit_cycle(tmp_path):
    """C_rot = 3 is stable (thesis Fig. 4.4): no 'stable 42.9 Hz cycle' of 2e-12 rad."""
    res = _cli(["limitcycle", "--set", "C_rot=3", "--json"], tmp_path)
    assert res.exit_code == 2, res.output
    assert "no limit cycle" in res.output and "stable" in res.output
    assert "max Re" in res.output and "Traceback" not in res.output
    res = _cli(["energy", "--set", "C_rot=3", "--json"], tmp_path)
    assert res.exit_code == 2 and "no limit cycle" in res.output


# --- numerical faults -----------------------------------------------------------------------
def test_integrator_failure_is_a_simulation_error_with_time_and_state():
    from plant.models import get_model
    from plant.params import BrakeParams
    from plant.schedules import step
    from plant.simulate import simulate

    p = BrakeParams().replace(u_src=1e6)
    m = get_model("single", p)
    with pytest.raises(SimulationError, match=r"at t = .* s; state there"):
        simulate(m, p, 1.0, inputs={"u_src": step(0.3, 0.0, p.u_src)}, rtol=1e-8,
                 atol=1e-10)


def test_scipy_methods_have_a_work_budget():
    from plant.models import get_model
    from plant.params import BrakeParams
    from plant.simulate import Simulator

    p = BrakeParams()
    sim = Simulator(get_model("single", p), p, method="LSODA", rtol=1e-8, atol=1e-10)
    sim.max_rhs_evals = 50
    with pytest.raises(SimulationError, match="budget of 50"):
        sim.run(1.0)


def test_out_of_range_operating_point_is_flagged(tmp_path):
    res = _cli(["eig", "--set", "u_src=1e6", "--json"], tmp_path)
    assert res.exit_code == 0, res.output
    assert "warning" in res.stderr and "small-angle" in res.stderr
    data = json.loads(res.stdout)
    assert data["valid"] is False and data["validity_problems"]
    ok = json.loads(_cli(["eig", "--json"], tmp_path).stdout)
    assert ok["valid"] is True


def test_missing_optional_dependency_names_the_extra(tmp_path, monkeypatch):
    study = tmp_path / "s.toml"
    study.write_text(_STUDY.format(name="dask"))
    monkeypatch.setitem(sys.modules, "distributed", None)
    res = _cli(["study", "run", study, "--dask-local", "1", "--out", tmp_path / "o"],
               tmp_path)
    assert res.exit_code == 2, res.output
    assert "mtbctl[dask]" in res.output and "Traceback" not in res.output


# --- studies: stale runs and worker lifetime -------------------------------------------------
def test_run_left_running_is_stale_and_its_chunks_are_refused(tmp_path):
    from mtbctl.study.spec import parse_study
    from mtbctl.study.store import ChunkResult, RunEndedError, StudyStore

    study = parse_study(_STUDY.format(name="stale"))
    with StudyStore.open_for_run(tmp_path, study) as store:
        crashed = store.begin_run("local processes x2", 2, 2)
    with StudyStore.open_existing(tmp_path) as store:
        assert store.runs()[0]["status"] == "stale"  # nobody holds the folder's lock
    from mtbctl.study.runner import _lock_folder

    lock = _lock_folder(tmp_path, study)  # the next run's coordinator
    try:
        with StudyStore.open_for_run(tmp_path, study) as store:
            new = store.begin_run("serial", 2, 2)
            runs = {r["run_id"]: r["status"] for r in store.runs()}
            assert runs == {crashed: "stale", new: "running"}
            with pytest.raises(RunEndedError):
                store.write_chunk(crashed, ChunkResult(0, [], "w", 0.0, rows=[]), [])
    finally:
        lock.close()


_COORDINATOR = textwrap.dedent("""
    import os, sys, time
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing
    from mtbctl.study.executors import _worker_init

    if __name__ == "__main__":
        pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_worker_init, initargs=(os.getpid(),))
        print(pool.submit(os.getpid).result(), flush=True)
        fut = pool.submit(time.sleep, 120)
        time.sleep(120)
""")


def test_pool_workers_die_with_a_killed_coordinator(tmp_path):
    import psutil

    script = tmp_path / "coord.py"
    script.write_text(_COORDINATOR)
    root = Path(__file__).resolve().parents[1]
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True,
                            cwd=root, env={**os.environ, "PYTHONPATH": str(root)})
    try:
        worker = int(proc.stdout.readline())
        assert psutil.pid_exists(worker)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline:
            if not psutil.pid_exists(worker) or psutil.Process(worker).status() == "zombie":
                break
            time.sleep(0.1)
        else:
            pytest.fail("the worker outlived its killed coordinator")
    finally:
        if proc.poll() is None:
            proc.kill()


def test_path_errors_survive_pickling():
    """Path errors keep message and fields across a process pool (pickle)."""
    import pickle

    from plant.errors import InputFileError, OutputPathError

    for e in (InputFileError("a.toml", "bad", "--config"), OutputPathError("out", "is a file")):
        back = pickle.loads(pickle.dumps(e))
        assert type(back) is type(e) and str(back) == str(e)
        assert (back.path, back.reason, back.option) == (e.path, e.reason, e.option)
