"""Run (or resume) a study: expand, skip what is stored, execute, store chunk by chunk.

Resume semantics: a chunk is either fully in the store or not at all (one transaction
per chunk), so a rerun on the same folder submits exactly the chunks that are missing and
recomputes nothing that finished. A study file whose hash differs from the stored one is
refused (:class:`~mtbctl.study.errors.StudyMismatchError`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from mtbctl.study.errors import StudyError
from mtbctl.study.executors import Executor, SerialExecutor
from mtbctl.study.spec import Study
from mtbctl.study.store import LOCK_NAME, STORE_NAME, StudyStore

__all__ = ["RunSummary", "pending_points", "run_study"]


@dataclass(frozen=True)
class RunSummary:
    """What a run did.

    Attributes
    ----------
    out_dir : str
        Study folder.
    study_hash : str
        Hash of the study.
    run_id : int
        Id of this run in the store.
    n_points, n_chunks : int
        Size of the study.
    computed_points, computed_chunks : int
        Points and chunks computed in this run.
    skipped_chunks : int
        Chunks already in the store (resumed).
    failed_points : int
        Points of this run whose analysis failed (stored with the reason).
    executor : str
        Executor description.
    """

    out_dir: str
    study_hash: str
    run_id: int
    n_points: int
    n_chunks: int
    computed_points: int
    computed_chunks: int
    skipped_chunks: int
    failed_points: int
    executor: str


def pending_points(study: Study, out_dir: str | Path) -> int:
    """Points of ``study`` not yet stored in ``out_dir`` (all of them for a new folder).

    Raises
    ------
    StudyMismatchError
        If ``out_dir`` holds results of a study with another hash.
    """
    from mtbctl.study.errors import StudyMismatchError
    from mtbctl.study.store import STORE_NAME

    if not (Path(out_dir) / STORE_NAME).exists():
        return study.n_points
    with StudyStore.open_existing(out_dir) as store:
        meta = store.meta()
        if meta.get("study_hash", study.hash) != study.hash:
            raise StudyMismatchError(
                f"the folder {str(out_dir)!r} holds results of another version of this "
                f"study (stored hash {meta['study_hash'][:12]}, file hash "
                f"{study.hash[:12]}); results are never mixed: run with a new --out "
                "folder, or delete the old one", path=study.path)
        done = store.finished_chunks()
    return sum(len(p) for cid, p in study.chunks() if cid not in done)


def run_study(study: Study, out_dir: str | Path, executor: Executor | None = None,
              progress: bool = True, console: Console | None = None) -> RunSummary:
    """Run ``study`` into ``out_dir``, resuming whatever is already stored.

    Parameters
    ----------
    study : Study
        The validated study.
    out_dir : path
        Study folder (created if missing).
    executor : Executor, optional
        Where chunks run (default: this process).
    progress : bool
        Show a progress bar with ETA (points).
    console : rich.console.Console, optional
        Where the bar goes (default stderr).

    Returns
    -------
    RunSummary

    Raises
    ------
    StudyMismatchError
        If ``out_dir`` holds results of a study with another hash.
    """
    executor = executor or SerialExecutor()
    created = not Path(out_dir).exists()
    lock = _lock_folder(Path(out_dir), study)
    try:
        store = StudyStore.open_for_run(out_dir, study)
    except BaseException:
        lock.close()
        if created:
            _remove_new_folder(Path(out_dir))
        raise
    try:
        chunks = study.chunks()
        done = store.finished_chunks()
        todo = [(cid, pts) for cid, pts in chunks if cid not in done]
        specs = dict(todo)
        n_todo = sum(len(p) for _, p in todo)
        run_id = store.begin_run(executor.description, len(todo), n_todo)
        sink = (str(store.path.resolve()), run_id) if executor.shared_storage else None
        tasks = ((cid, pts, study.analyses, study.options, sink) for cid, pts in todo)
        failed = computed = n_chunks = 0
        status = "interrupted"
        bar = Progress(
            TextColumn("[bold]{task.description}"), BarColumn(bar_width=24),
            MofNCompleteColumn(),
            TextColumn("points"), TimeElapsedColumn(), TextColumn("ETA"),
            TimeRemainingColumn(), console=console or Console(stderr=True),
            disable=not progress, transient=False)
        try:
            with bar:
                tid = bar.add_task(study.name,
                                   total=study.n_points,
                                   completed=study.n_points - n_todo)
                for result in executor.run(tasks):
                    if not result.stored:
                        store.write_chunk(run_id, result, specs[result.chunk_id])
                    n_chunks += 1
                    computed += len(result.points)
                    failed += sum(p.status != "ok" for p in result.points)
                    bar.advance(tid, len(result.points))
            status = "finished"
        finally:
            store.end_run(run_id, status)
        return RunSummary(
            out_dir=str(out_dir), study_hash=study.hash, run_id=run_id,
            n_points=study.n_points, n_chunks=study.n_chunks, computed_points=computed,
            computed_chunks=n_chunks, skipped_chunks=len(done), failed_points=failed,
            executor=executor.description)
    finally:
        store.close()
        lock.close()


def _remove_new_folder(out_dir: Path) -> None:
    """Remove a study folder this run created and could not start (only its own files)."""
    for name in (STORE_NAME, f"{STORE_NAME}-wal", f"{STORE_NAME}-shm", LOCK_NAME):
        (out_dir / name).unlink(missing_ok=True)
    try:
        out_dir.rmdir()
    except OSError:
        pass


def _lock_folder(out_dir: Path, study: Study):
    """Hold an exclusive lock on the study folder for the run (released even on kill).

    Two runs on one folder would compute the same missing chunks; the second is refused.
    """
    import fcntl

    out_dir.mkdir(parents=True, exist_ok=True)
    handle = open(out_dir / LOCK_NAME, "w")  # held (locked) for the whole run
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        raise StudyError(f"another 'mtbctl study run' is writing to {str(out_dir)!r}; wait "
                         "for it or use another --out folder", path=study.path) from None
    return handle
