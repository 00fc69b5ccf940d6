"""Executors: a 2-worker Dask LocalCluster gives exactly the local executor's results."""

from __future__ import annotations

import math

import pytest

from mtbctl.study.executors import DaskExecutor, LocalExecutor, SerialExecutor
from mtbctl.study.runner import run_study
from mtbctl.study.spec import parse_study
from mtbctl.study.store import StudyStore

STUDY = """\
[study]
name = "exec"
models = ["single", "double-series", "double-parallel"]
analyses = ["eig", "steady_state"]
seed = 11
chunk_size = 6

[grid.C_rot]
range = [0.6, 2.6]
n = 6

[grid.k_mu]
random = "uniform"
low = -0.04
high = 0.0
n = 4
"""


def _results(out) -> dict:
    with StudyStore.open_existing(out) as store:
        assert store.integrity_problems() == []
        return {p["point_id"]: (p["model"], p["axes"], p["params"], p["seed"], p["status"],
                                p["scalars"], p["arrays"]) for p in store.points()}


def _same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for pid in a:
        for x, y in zip(a[pid][:5], b[pid][:5]):
            assert x == y, pid
        sa, sb = a[pid][5], b[pid][5]
        assert sa.keys() == sb.keys()
        for k in sa:
            assert sa[k] == sb[k] or (math.isnan(sa[k]) and math.isnan(sb[k])), (pid, k)
        assert a[pid][6] == b[pid][6]


@pytest.fixture(scope="module")
def local_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    study = parse_study(STUDY)
    with LocalExecutor(2) as ex:
        summary = run_study(study, out, ex, progress=False)
    assert summary.computed_points == study.n_points == 72
    return _results(out)


@pytest.mark.slow
def test_dask_local_cluster_matches_local_processes(local_results, tmp_path):
    pytest.importorskip("distributed")
    study = parse_study(STUDY)
    with DaskExecutor(n_local=2) as ex:           # a real 2-process cluster
        assert len(ex._client.nthreads()) == 2
        assert ex.shared_storage                  # workers commit their chunks
        summary = run_study(study, tmp_path / "shared", ex, progress=False)
        # as with a remote scheduler: workers return rows, the coordinator stores them
        ex.shared_storage = False
        remote = run_study(study, tmp_path / "remote", ex, progress=False)
    assert summary.computed_points == remote.computed_points == 72
    assert summary.executor.startswith("dask")
    _same(local_results, _results(tmp_path / "shared"))
    _same(local_results, _results(tmp_path / "remote"))


def test_serial_matches_local_processes(local_results, tmp_path):
    run_study(parse_study(STUDY), tmp_path, SerialExecutor(), progress=False)
    _same(local_results, _results(tmp_path))


def test_progress_bar_renders(tmp_path):
    import io

    from rich.console import Console

    buf = io.StringIO()
    console = Console(file=buf, force_terminal=False, width=120)
    text = STUDY.replace("n = 6", "n = 2").replace(
        'models = ["single", "double-series", "double-parallel"]', 'models = ["single"]')
    run_study(parse_study(text), tmp_path, SerialExecutor(), progress=True, console=console)
    out = buf.getvalue()
    assert "8/8" in out and "ETA" in out
