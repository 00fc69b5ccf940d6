"""Executors: where the chunks of a study run.

All executors take chunk tasks (:data:`~mtbctl.study.worker.ChunkTask`) and yield
:class:`~mtbctl.study.store.ChunkResult` objects as they finish; the coordinator writes
each to the store. Results do not depend on the executor: every point is computed from
its own parameters and seed by the same function, and the store orders by point id.

- :class:`SerialExecutor`: in this process (``--workers 0``; debugging, tiny studies).
- :class:`LocalExecutor`: a ``concurrent.futures.ProcessPoolExecutor`` (default).
- :class:`DaskExecutor`: a Dask distributed cluster, an existing scheduler
  (``--scheduler ADDRESS``; the workers need mtbctl installed) or a ``LocalCluster``
  started and stopped here (``--dask-local N``).

A Dask task lost with its worker is retried (twice) elsewhere. At most ``window``
chunks are in flight, so memory stays bounded on large studies and
an interruption loses at most that many chunks of work.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

from mtbctl.study.store import ChunkResult
from mtbctl.study.worker import ChunkTask, run_chunk, run_chunk_for_store

__all__ = ["DaskExecutor", "Executor", "LocalExecutor", "SerialExecutor", "make_executor"]


def _ignore_sigint() -> None:
    """Ctrl-C is handled by the coordinator, which stops the pool."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _worker_init(coordinator: int) -> None:
    """Worker initializer: ignore Ctrl-C and die with the coordinator.

    A worker must not outlive a killed coordinator (it would go on computing and
    committing chunks after the folder's lock is released). On Linux the kernel kills
    it (``PR_SET_PDEATHSIG``); everywhere a watchdog thread exits the worker once its
    parent is gone. The store also refuses chunks of a run that is no longer running.
    """
    _ignore_sigint()
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != coordinator:  # died before the request took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(coordinator,), daemon=True,
                     name="mtbctl-parent-watch").start()


def _watch_parent(coordinator: int, every_s: float = 0.5) -> None:
    while True:
        time.sleep(every_s)
        if os.getppid() != coordinator:
            os._exit(1)


class Executor:
    """Base class: a context manager with :meth:`run` and a description.

    ``shared_storage`` is True when the workers see the coordinator's file system, so
    they commit their chunks to the store themselves.
    """

    description = "executor"
    shared_storage = False

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Release workers."""

    def run(self, tasks: Iterable[ChunkTask]) -> Iterator[ChunkResult]:
        """Yield the result of every task, in completion order."""
        raise NotImplementedError


class SerialExecutor(Executor):
    """Run chunks one after the other in this process."""

    description = "serial"

    def run(self, tasks: Iterable[ChunkTask]) -> Iterator[ChunkResult]:
        for task in tasks:
            yield run_chunk(task)


class LocalExecutor(Executor):
    """Run chunks on local worker processes (``spawn`` start method, as on every OS).

    Parameters
    ----------
    workers : int
        Number of processes.
    window : int, optional
        Chunks in flight (default 4 per worker).
    """

    def __init__(self, workers: int, window: int | None = None) -> None:
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = workers
        self.window = window or 4 * workers
        self.shared_storage = True
        self.description = f"local processes x{workers}"
        self._pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
            initializer=_worker_init, initargs=(os.getpid(),))

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)

    def run(self, tasks: Iterable[ChunkTask]) -> Iterator[ChunkResult]:
        it = iter(tasks)
        pending = set()
        for task in it:
            pending.add(self._pool.submit(run_chunk_for_store, task))
            if len(pending) >= self.window:
                break
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
                nxt = next(it, None)
                if nxt is not None:
                    pending.add(self._pool.submit(run_chunk_for_store, nxt))


class DaskExecutor(Executor):
    """Run chunks on a Dask distributed cluster.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running scheduler (``tcp://host:8786``).
    n_local : int, optional
        Start a ``LocalCluster`` with this many single-threaded worker processes.
    processes : bool
        Worker processes (True) or threads of this process (False) for ``n_local``.
    shared_storage : bool, optional
        Whether the workers see this machine's file system (default: True for a local
        cluster, False for a scheduler address).
    window : int, optional
        Chunks in flight (default 4 per worker thread).
    """

    def __init__(self, scheduler: str | None = None, n_local: int | None = None,
                 processes: bool = True, window: int | None = None,
                 shared_storage: bool | None = None) -> None:
        from distributed import Client, LocalCluster

        if (scheduler is None) == (n_local is None):
            raise ValueError("give exactly one of scheduler or n_local")
        self._cluster = None
        if scheduler is not None:
            self._client = Client(scheduler)
            self.description = f"dask scheduler {scheduler}"
        else:
            self._cluster = LocalCluster(n_workers=n_local, threads_per_worker=1,
                                         processes=processes, dashboard_address=None)
            self._client = Client(self._cluster)
            self.description = f"dask LocalCluster x{n_local}"
        self.shared_storage = (scheduler is None) if shared_storage is None else shared_storage
        n_threads = max(sum(self._client.nthreads().values()), 1)
        self.window = window or 4 * n_threads

    def close(self) -> None:
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()

    def run(self, tasks: Iterable[ChunkTask]) -> Iterator[ChunkResult]:
        from distributed import as_completed

        it = iter(tasks)
        first = []
        for task in it:
            first.append(self._client.submit(run_chunk_for_store, task, pure=False, retries=2))
            if len(first) >= self.window:
                break
        queue = as_completed(first)
        for fut in queue:
            result = fut.result()
            fut.release()
            yield result
            nxt = next(it, None)
            if nxt is not None:
                queue.add(self._client.submit(run_chunk_for_store, nxt, pure=False, retries=2))


def make_executor(workers: int | None = None, scheduler: str | None = None,
                  dask_local: int | None = None) -> Executor:
    """The executor the CLI options describe (local processes by default)."""
    if scheduler is not None and dask_local is not None:
        raise ValueError("give --scheduler or --dask-local, not both")
    if scheduler is not None or dask_local is not None:
        return DaskExecutor(scheduler=scheduler, n_local=dask_local)
    if workers is None:
        workers = max(1, min(multiprocessing.cpu_count(), 8))
    if workers == 0:
        return SerialExecutor()
    return LocalExecutor(workers)
