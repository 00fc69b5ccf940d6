"""The task a worker runs: one chunk of points -> plain results.

:func:`run_chunk` is a module-level function of plain arguments (picklable for process
pools and Dask). Each point runs every analysis of the study; a point whose steady state
does not exist (fold of the branch) or whose analysis fails is stored as ``failed`` with
the reason, so a map keeps its holes visible instead of crashing the study. When an
analysis needs the steady state, the whole chunk's steady states and system matrices are
computed first in one vectorised call (:func:`~mtbctl.study.analyses.prefill_steady_states`).
"""

from __future__ import annotations

import os
import socket
import threading
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from mtbctl.study.analyses import prefill_steady_states
from mtbctl.study.catalogue import ANALYSES, PLANT_ERRORS, PointContext
from mtbctl.study.store import ChunkResult, PointResult, StudyStore, encode_rows
from plant.params import BrakeParams

__all__ = ["ChunkTask", "run_chunk", "run_chunk_for_store", "split_outputs"]

ChunkTask = tuple
"""``(chunk_id, points, analysis names, options per analysis[, sink])``; ``sink`` is
``(store path, run id)`` when the worker shares the study folder's file system and
commits its chunk itself, or absent/None to return the rows to the coordinator."""

_STORES: dict[tuple[str, int], StudyStore] = {}
"""Store connections of this worker process, by path and thread."""

_EXPECTED = PLANT_ERRORS


def split_outputs(out: Mapping[str, Any]) -> tuple[dict[str, float], dict[str, list]]:
    """Split a flat analysis dict into float scalars and list-valued arrays."""
    scalars, arrays = {}, {}
    for k, v in out.items():
        if isinstance(v, np.ndarray | list | tuple):
            arrays[k] = np.asarray(v).tolist()
        else:
            scalars[k] = float(v)
    return scalars, arrays


def run_chunk(task: ChunkTask) -> ChunkResult:
    """Run every analysis on every point of a chunk.

    Parameters
    ----------
    task : ChunkTask
        ``(chunk_id, points, analyses, options)``.

    Returns
    -------
    ChunkResult
        Results in point order, with the worker's host:pid and the chunk's wall time.
    """
    chunk_id, points, analyses, options = task[:4]
    t0 = time.perf_counter()
    contexts = [PointContext(point_id=p.point_id, model_name=p.model, design=p.design,
                             params=BrakeParams(**p.params), axes=dict(p.axes), seed=p.seed,
                             controller=p.controller, scenario=p.scenario) for p in points]
    results = {c.point_id: PointResult(c.point_id) for c in contexts}
    if any("steady_state" in ANALYSES[a].needs for a in analyses):
        t = time.perf_counter()
        try:
            prefill_steady_states(contexts)
        except _EXPECTED:
            pass              # the point-wise solver below handles (and reports) them
        share = (time.perf_counter() - t) / max(len(contexts), 1)
        for r in results.values():
            r.elapsed_s += share
    for name in analyses:
        analysis = ANALYSES[name]
        live = [c for c in contexts if results[c.point_id].status == "ok"]
        if analysis.batch is not None:
            t = time.perf_counter()
            outs = analysis.batch(live, options.get(name, {}))
            share = (time.perf_counter() - t) / max(len(live), 1)
            for c, out in zip(live, outs):
                if isinstance(out, BaseException):
                    _fail(results[c.point_id], name, out, share)
                else:
                    _merge(results[c.point_id], out, share)
            continue
        for c in live:
            t = time.perf_counter()
            try:
                out = analysis.func(c, options.get(name, {}))
            except _EXPECTED as exc:
                _fail(results[c.point_id], name, exc, time.perf_counter() - t)
                continue
            _merge(results[c.point_id], out, time.perf_counter() - t)
    ordered = [results[p.point_id] for p in points]
    return ChunkResult(chunk_id=chunk_id, points=ordered,
                       worker=f"{socket.gethostname()}:{os.getpid()}",
                       elapsed_s=time.perf_counter() - t0,
                       rows=encode_rows(chunk_id, ordered, points))


def run_chunk_for_store(task: ChunkTask) -> ChunkResult:
    """:func:`run_chunk` for another process.

    With a ``sink`` the worker commits the chunk to the store itself (one transaction;
    SQLite serialises concurrent writers) and returns only the statuses, so the
    coordinator neither unpickles nor inserts results. Without one the outputs travel
    once, as encoded store rows. Either way the per-point dicts are dropped (status and
    error stay).
    """
    result = run_chunk(task)
    sink = task[4] if len(task) > 4 else None
    if sink is not None:
        path, run_id = sink
        key = (path, threading.get_ident())     # sqlite connections stay in their thread
        store = _STORES.get(key)
        if store is None:
            store = _STORES[key] = StudyStore(path)
        store.write_chunk(run_id, result, task[1])
        result.rows = None
        result.stored = True
    for r in result.points:
        r.scalars, r.arrays = {}, {}
    return result


def _fail(result: PointResult, analysis: str, exc: BaseException, elapsed: float) -> None:
    result.status, result.error = "failed", f"{analysis}: {type(exc).__name__}: {exc}"
    result.scalars, result.arrays = {}, {}
    result.elapsed_s += elapsed


def _merge(result: PointResult, out: Mapping[str, Any], elapsed: float) -> None:
    scalars, arrays = split_outputs(out)
    result.scalars.update(scalars)
    result.arrays.update(arrays)
    result.elapsed_s += elapsed
