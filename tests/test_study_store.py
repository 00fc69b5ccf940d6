"""Result store: a killed run resumes without recomputing, changed studies are refused,
the report builds from the store alone."""

from __future__ import annotations

import csv
import math
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mtbctl.study.errors import StudyMismatchError
from mtbctl.study.executors import SerialExecutor
from mtbctl.study.report import build_report
from mtbctl.study.runner import run_study
from mtbctl.study.spec import load_study, parse_study
from mtbctl.study.store import STORE_NAME, StudyStore

ROOT = Path(__file__).resolve().parents[1]

SMALL = """\
[study]
name = "small"
models = ["single", "double-series"]
analyses = ["eig", "steady_state"]
chunk_size = 5

[grid.C_rot]
range = [1.0, 2.6]
n = 5

[grid]
k_mu = [-0.03, -0.02, -0.01]
"""

# 6000 points in 300 chunks (~0.5 ms a point): long enough to be killed after a few
# chunks; the worker commits its chunks itself, so the kill can hit it mid-transaction.
BIG = """\
[study]
name = "big"
models = ["single"]
analyses = ["eig"]
chunk_size = 20

[grid.C_rot]
range = [0.5, 2.5]
n = 100

[grid.k_mu]
range = [-0.04, 0.0]
n = 60
"""


def _chunks_stored(db: Path) -> int:
    try:
        with sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5) as conn:
            return conn.execute("SELECT COUNT(*) FROM chunks").fetchone()[0]
    except sqlite3.OperationalError:
        return 0


@pytest.mark.slow
def test_killed_run_resumes_without_recomputing(tmp_path):
    study_file = tmp_path / "big.toml"
    study_file.write_text(BIG)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen(
        [sys.executable, "-m", "mtbctl", "study", "run", str(study_file), "--out", str(out),
         "--workers", "1", "--quiet", "--no-report"],
        cwd=ROOT, env=env, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    db = out / STORE_NAME
    deadline = time.monotonic() + 120
    while _chunks_stored(db) < 3:
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.monotonic() < deadline, "the study never stored 3 chunks"
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)          # the run and its worker process
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL

    study = load_study(study_file)
    with StudyStore.open_existing(out) as store:
        assert store.integrity_problems() == []           # no partial record
        k_chunks, k_points = store.count("chunks"), store.count("points")
        before = {p["point_id"]: p["scalars"] for p in store.points()}
    assert 3 <= k_chunks < study.n_chunks, "killed too late to test resuming"
    assert k_points == 20 * k_chunks

    summary = run_study(study, out, SerialExecutor(), progress=False)
    assert summary.skipped_chunks == k_chunks
    assert summary.computed_points == study.n_points - k_points   # nothing finished redone
    with StudyStore.open_existing(out) as store:
        assert store.integrity_problems() == []
        assert store.count("points") == study.n_points
        runs = store.runs()
        assert [r["n_points"] for r in runs] == [study.n_points, study.n_points - k_points]
        assert runs[0]["status"] == "stale"                  # killed: marked on resume
        assert runs[1]["status"] == "finished"
        pts = store.points()
    assert [p["point_id"] for p in pts] == list(range(study.n_points))
    run1 = [p for p in pts if p["run_id"] == 1]
    assert len(run1) == k_points                              # finished points untouched
    assert all(p["scalars"] == before[p["point_id"]] for p in run1)
    assert all(p["run_id"] == 2 for p in pts if p["point_id"] not in before)


def test_changed_study_is_refused(tmp_path):
    out = tmp_path / "out"
    study = parse_study(SMALL, "small.toml")
    run_study(study, out, SerialExecutor(), progress=False)
    changed = parse_study(SMALL.replace("n = 5", "n = 6"), "small.toml")
    with pytest.raises(StudyMismatchError, match="new --out"):
        run_study(changed, out, SerialExecutor(), progress=False)
    with StudyStore.open_existing(out) as store:
        assert store.count("points") == study.n_points           # nothing mixed in
        assert len(store.runs()) == 1


def test_cli_refuses_changed_study(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(SMALL)
    out = tmp_path / "out"
    run_study(load_study(f), out, SerialExecutor(), progress=False)
    f.write_text(SMALL.replace("k_mu = [-0.03, -0.02, -0.01]", "k_mu = [-0.03]"))
    res = subprocess.run([sys.executable, "-m", "mtbctl", "study", "run", str(f), "--out",
                          str(out), "--workers", "0", "--quiet"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert "another version of this study" in res.stderr and "--out" in res.stderr


def test_report_from_store_alone(tmp_path):
    work = tmp_path / "work"
    work.mkdir()
    f = work / "small.toml"
    f.write_text(SMALL)
    run_study(load_study(f), work / "out", SerialExecutor(), progress=False)
    # a fresh folder holding only the store: no study file, no study objects
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(work / "out" / STORE_NAME, alone / STORE_NAME)
    shutil.rmtree(work)
    paths = build_report(alone)
    html = paths.html.read_text()
    md = paths.markdown.read_text()
    assert "data:image/png;base64," in html and "<img" in html
    assert "src='figures" not in html                      # self-contained
    assert "figures/map_0_C_rot_k_mu.png" in md
    assert (alone / "report" / "figures" / "map_0_C_rot_k_mu.png").stat().st_size > 1000
    with StudyStore.open_existing(alone) as store:
        stored = {p["point_id"]: p for p in store.points()}
        assert store.meta()["study_hash"] in md
    # every CSV row is traceable: its numbers are exactly the store's for that point id
    rows = list(csv.DictReader(paths.csv.open()))
    assert len(rows) == len(stored) == 30
    for r in rows:
        p = stored[int(r["point_id"])]
        assert float(r["C_rot"]) == p["axes"]["C_rot"]
        assert r["model"] == p["model"]
        for name, value in p["scalars"].items():
            if math.isnan(value):
                assert r[name] == ""
            else:
                assert float(r[name]) == value
    # the extremes table names the point of the largest max Re(lambda) of each group
    single = [p for p in stored.values() if p["model"] == "single"]
    worst = max(single, key=lambda p: p["scalars"]["eig.max_re"])
    assert f"| single | max | {worst['point_id']} |" in md


def test_concurrent_run_on_one_folder_is_refused(tmp_path):
    import fcntl

    from mtbctl.study.errors import StudyError

    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".run.lock", "w") as held:           # as a running 'study run' holds it
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(StudyError, match="another 'mtbctl study run'"):
            run_study(parse_study(SMALL), out, SerialExecutor(), progress=False)
    summary = run_study(parse_study(SMALL), out, SerialExecutor(), progress=False)
    assert summary.computed_points == 30                  # lock released: runs normally


def _wal_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(STORE_NAME + "-"))


def test_reading_a_store_leaves_no_wal_files_and_cannot_write(tmp_path):
    """A finished store is one file: the last connection to close (here a reader) removes
    the -wal and -shm files of the WAL journal, and a reader refuses writes."""
    study = parse_study(SMALL)
    run_study(study, tmp_path / "out", SerialExecutor(), progress=False)
    out = tmp_path / "out"
    assert _wal_files(out) == []
    with StudyStore.open_existing(out) as store:
        n = store.count("points")
        assert _wal_files(out)  # a WAL reader needs them while it is open
        with pytest.raises(sqlite3.OperationalError, match="readonly"):
            store.conn.execute("DELETE FROM points")
    assert _wal_files(out) == []
    with StudyStore.open_existing(out) as store:
        assert store.count("points") == n == 30
    # and while a writer holds the store, a reader closing does not remove its journal
    writer = StudyStore(out / STORE_NAME)
    writer.conn.execute("BEGIN")
    writer.conn.execute("UPDATE meta SET value = value WHERE key = 'n_points'")
    writer.conn.execute("COMMIT")
    with StudyStore.open_existing(out) as store:
        assert store.count("points") == 30
    assert (out / (STORE_NAME + "-wal")).exists()
    writer.close()
    assert _wal_files(out) == []
