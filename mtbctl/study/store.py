"""The result store of a study: one SQLite file per study folder.

Why SQLite (and not a columnar file per chunk): it is in the standard library (no
pyarrow/pandas on the target machines), one file holds the study spec, the hash, the
software version and every result, and a transaction makes a finished chunk visible
all at once or not at all -- a killed run leaves no partial record, with no temporary
files or rename protocol to get right. WAL mode lets ``mtbctl study report`` read while
a run writes; with ``synchronous=NORMAL`` a commit survives any crash or kill of the
process (a power cut may lose the last commits, never leave half of one). Local workers
(processes, a Dask LocalCluster) commit their own chunks -- SQLite serialises the
writers, each commit is one chunk -- so the coordinator only counts; remote Dask workers
return their points encoded as rows and the coordinator inserts them. Either way the
coordinator does not become the bottleneck of a parallel run.

Schema (``SCHEMA`` below)::

    meta(key, value)              study_hash, spec (canonical JSON), source (TOML text),
                                  software (JSON), schema, n_points, n_chunks, created_at
    runs(run_id, started_at, finished_at, executor, n_chunks, n_points, status, software)
    chunks(chunk_id, run_id, n_points, elapsed_s, worker, finished_at)
    points(point_id, chunk_id, run_id, model, design, controller, scenario,
           axes JSON, params JSON, seed, status, error, elapsed_s,
           scalars JSON {name: float, NaN as null}, arrays JSON {name: list})

A point row exists only together with its chunk row and all its outputs. Outputs are
one JSON object per point (one row per point keeps a chunk commit cheap: the coordinator
must not become the bottleneck of a parallel run); query them with SQLite's JSON
functions, e.g. ``SELECT point_id, json_extract(scalars, '$."eig.max_re"') FROM points``.
"""

from __future__ import annotations

import json
import math
import sqlite3
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mtbctl.study.errors import StudyError, StudyMismatchError
from mtbctl.study.spec import Study

__all__ = ["LOCK_NAME", "SCHEMA", "STORE_NAME", "ChunkResult", "PointResult", "RunEndedError",
           "StudyStore", "encode_rows", "folder_locked", "software_info"]

STORE_NAME = "study.sqlite"
"""File name of the store inside a study folder."""

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    run_id INTEGER PRIMARY KEY AUTOINCREMENT, started_at TEXT NOT NULL, finished_at TEXT,
    executor TEXT NOT NULL, n_chunks INTEGER NOT NULL, n_points INTEGER NOT NULL,
    status TEXT NOT NULL, software TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS chunks (
    chunk_id INTEGER PRIMARY KEY, run_id INTEGER NOT NULL REFERENCES runs(run_id),
    n_points INTEGER NOT NULL, elapsed_s REAL NOT NULL, worker TEXT NOT NULL,
    finished_at TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS points (
    point_id INTEGER PRIMARY KEY, chunk_id INTEGER NOT NULL REFERENCES chunks(chunk_id),
    run_id INTEGER NOT NULL, model TEXT NOT NULL, design TEXT NOT NULL,
    controller TEXT NOT NULL, scenario TEXT, axes TEXT NOT NULL, params TEXT NOT NULL,
    seed INTEGER NOT NULL, status TEXT NOT NULL, error TEXT, elapsed_s REAL NOT NULL,
    scalars TEXT NOT NULL, arrays TEXT NOT NULL);
"""


class RunEndedError(RuntimeError):
    """A worker tried to store a chunk of a run that is no longer running (its
    coordinator finished, was interrupted or died)."""


LOCK_NAME = ".run.lock"
"""Lock file of a study folder, held (flock) by the coordinator of a run."""


def folder_locked(folder: str | Path) -> bool:
    """Whether a coordinator holds the run lock of ``folder``."""
    import fcntl

    path = Path(folder) / LOCK_NAME
    if not path.exists():
        return False
    try:
        handle = open(path)
    except OSError:
        return False
    with handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return True
        fcntl.flock(handle, fcntl.LOCK_UN)
        return False


def software_info() -> dict[str, str]:
    """Versions of mtbctl and the numerical libraries that determine the results."""
    import casadi
    import numpy
    import scipy

    try:
        from importlib.metadata import version

        mtb = version("mtbctl")
    except Exception:  # not installed: read pyproject beside the package
        import tomllib

        pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
        try:
            mtb = tomllib.loads(pyproject.read_text())["project"]["version"] + "+source"
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            mtb = "unknown"
    return {"mtbctl": mtb, "numpy": numpy.__version__, "scipy": scipy.__version__,
            "casadi": casadi.CasadiMeta.version()}


@dataclass
class PointResult:
    """Outputs of one point as returned by a worker.

    Attributes
    ----------
    point_id : int
        The point.
    status : str
        ``ok`` or ``failed`` (the error names the analysis and the reason).
    error : str or None
        Error text of a failed point.
    scalars : dict of str to float
        Float outputs.
    arrays : dict of str to list
        Array and label outputs.
    elapsed_s : float
        Compute time of the point (s).
    """

    point_id: int
    status: str = "ok"
    error: str | None = None
    scalars: dict[str, float] = field(default_factory=dict)
    arrays: dict[str, list] = field(default_factory=dict)
    elapsed_s: float = 0.0


@dataclass
class ChunkResult:
    """A finished chunk: its points' results and where it ran.

    ``rows`` holds the points as store rows without the run id (see :func:`encode_rows`);
    workers fill it in so that the coordinating process only inserts them. ``stored``
    is True when the worker has already committed the chunk itself.
    """

    chunk_id: int
    points: list[PointResult]
    worker: str
    elapsed_s: float
    rows: list[tuple] | None = None
    stored: bool = False


def encode_rows(chunk_id: int, results: Sequence[PointResult], specs: Sequence) -> list[tuple]:
    """Rows of the ``points`` table for a chunk, without the run id (JSON encoded).

    Parameters
    ----------
    chunk_id : int
        The chunk.
    results : sequence of PointResult
        Its results.
    specs : sequence of PointSpec
        Its points (grid values and parameters are stored with the results).
    """
    by_id = {p.point_id: p for p in specs}
    rows = []
    for r in results:
        p = by_id[r.point_id]
        rows.append((
            r.point_id, chunk_id, p.model, p.design, p.controller, p.scenario,
            json.dumps(p.axes), json.dumps(p.params), p.seed, r.status, r.error, r.elapsed_s,
            json.dumps({k: _nan_to_none(v) for k, v in r.scalars.items()}, allow_nan=False),
            json.dumps(r.arrays)))
    return rows


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def _nan_to_none(v: float) -> float | None:
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


class StudyStore:
    """The SQLite store of one study folder.

    Use :meth:`open_for_run` to create or resume a study and :meth:`open_existing` to
    read one (reports).
    """

    def __init__(self, path: Path, readonly: bool = False) -> None:
        self.path = Path(path)
        # A reader opens the file read-write and refuses writes (query_only): the last
        # connection to close a WAL store removes its -wal and -shm files, which a
        # connection opened with mode=ro cannot do (it would leave them next to the study
        # file). mode=rw opens a write-protected file read-only and never creates one.
        uri = f"file:{self.path}?mode=rw" if readonly else f"file:{self.path}"
        self.conn = sqlite3.connect(uri, uri=True, timeout=30.0, isolation_level=None)
        try:
            if readonly:
                self.conn.execute("PRAGMA query_only=ON")
            self._check_foreign(readonly)
            if not readonly:
                self.conn.execute("PRAGMA journal_mode=WAL")
                self.conn.execute("PRAGMA synchronous=NORMAL")
                self.conn.executescript(SCHEMA)
            self.conn.execute("PRAGMA foreign_keys=ON")
        except sqlite3.DatabaseError as exc:
            self.conn.close()
            raise StudyError(f"is not a study store: the file is corrupt or not SQLite "
                             f"({exc})", path=self.path) from None
        except StudyError:
            self.conn.close()
            raise

    def _check_foreign(self, readonly: bool) -> None:
        """Refuse an SQLite file that is not (or not yet, when reading) a study store."""
        tables = {r[0] for r in self.conn.execute(
            "SELECT name FROM sqlite_master WHERE type = 'table'")}
        ours = {"meta", "runs", "chunks", "points"}
        if readonly and not ours <= tables:
            raise StudyError(f"is not a study store (tables {sorted(tables) or 'none'}; "
                             f"expected {sorted(ours)})", path=self.path)
        if not readonly and tables - ours - {"sqlite_sequence"}:
            raise StudyError(f"is an SQLite file of something else (tables "
                             f"{sorted(tables - ours)}); refusing to add study tables to it",
                             path=self.path)
        if readonly:
            meta = dict(self.conn.execute("SELECT key, value FROM meta"))
            missing = [k for k in ("study_hash", "n_points", "n_chunks") if k not in meta]
            if missing:
                raise StudyError(f"is not a complete study store (meta lacks "
                                 f"{', '.join(missing)})", path=self.path)

    # --- opening ----------------------------------------------------------------------
    @classmethod
    def open_for_run(cls, out_dir: str | Path, study: Study) -> StudyStore:
        """Create the store for ``study`` in ``out_dir`` or reopen it to resume.

        Raises
        ------
        StudyMismatchError
            If ``out_dir`` holds a store of a study with another hash.
        """
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        store = cls(out_dir / STORE_NAME)
        meta = store.meta()
        if "study_hash" in meta:
            if meta["study_hash"] != study.hash:
                store.close()
                raise StudyMismatchError(
                    f"the folder {str(out_dir)!r} holds results of another version of this "
                    f"study (stored hash {meta['study_hash'][:12]}, file hash "
                    f"{study.hash[:12]}); results are never mixed: run with a new --out "
                    "folder, or delete the old one", path=study.path)
            store._set_meta({"report": json.dumps(study.report, sort_keys=True)})
        else:
            store._set_meta({
                "study_hash": study.hash,
                "schema": "1",
                "spec": json.dumps(study.canonical(), sort_keys=True),
                "report": json.dumps(study.report, sort_keys=True),
                "source": study.source,
                "source_path": study.path or "",
                "name": study.name,
                "description": study.description,
                "software": json.dumps(software_info(), sort_keys=True),
                "n_points": str(study.n_points),
                "n_chunks": str(study.n_chunks),
                "created_at": _now(),
            })
        return store

    @classmethod
    def open_existing(cls, out_dir: str | Path) -> StudyStore:
        """Open the store of an existing study folder read-only."""
        folder = Path(out_dir)
        path = folder / STORE_NAME
        if not folder.exists():
            raise StudyError("does not exist: not a study folder", path=folder)
        if not folder.is_dir():
            raise StudyError("is a file; expected a study folder (holding "
                             f"{STORE_NAME})", path=folder)
        if not path.is_file():
            raise StudyError(f"is not a study folder: {STORE_NAME} is missing", path=folder)
        return cls(path, readonly=True)

    def close(self) -> None:
        """Close the connection."""
        self.conn.close()

    def __enter__(self) -> StudyStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- meta and runs ----------------------------------------------------------------
    def _set_meta(self, items: dict[str, str]) -> None:
        with self._transaction():
            self.conn.executemany("INSERT OR REPLACE INTO meta VALUES (?, ?)", items.items())

    def meta(self) -> dict[str, str]:
        """All meta entries."""
        return dict(self.conn.execute("SELECT key, value FROM meta"))

    def mark_stale_runs(self) -> int:
        """Mark runs still recorded as ``running`` as ``stale`` and return how many.

        Called by a new run while it holds the folder's lock: a run recorded as running
        then belongs to a coordinator that crashed or was killed.
        """
        with self._transaction():
            cur = self.conn.execute("UPDATE runs SET status = 'stale', finished_at = ? "
                                    "WHERE status = 'running'", (_now(),))
        return int(cur.rowcount)

    def begin_run(self, executor: str, n_chunks: int, n_points: int) -> int:
        """Record the start of a run and return its id."""
        self.mark_stale_runs()
        with self._transaction():
            cur = self.conn.execute(
                "INSERT INTO runs (started_at, executor, n_chunks, n_points, status, software)"
                " VALUES (?, ?, ?, ?, 'running', ?)",
                (_now(), executor, n_chunks, n_points, json.dumps(software_info())))
        if cur.lastrowid is None:  # sqlite3 sets it after every successful INSERT
            raise RuntimeError("the study store returned no id for the new run")
        return cur.lastrowid

    def end_run(self, run_id: int, status: str) -> None:
        """Record the end of a run (``finished`` or ``interrupted``)."""
        with self._transaction():
            self.conn.execute("UPDATE runs SET finished_at = ?, status = ? WHERE run_id = ?",
                              (_now(), status, run_id))

    def runs(self) -> list[dict[str, Any]]:
        """All runs, oldest first; a ``running`` run whose coordinator no longer holds
        the folder's lock is reported as ``stale`` (the next run records it so)."""
        cur = self.conn.execute("SELECT * FROM runs ORDER BY run_id")
        cols = [c[0] for c in cur.description]
        out = [dict(zip(cols, row)) for row in cur]
        if any(r["status"] == "running" for r in out) and not folder_locked(self.path.parent):
            for r in out:
                if r["status"] == "running":
                    r["status"] = "stale"
        return out

    # --- chunks -------------------------------------------------------------------------
    def finished_chunks(self) -> set[int]:
        """Ids of the chunks whose results are stored."""
        return {r[0] for r in self.conn.execute("SELECT chunk_id FROM chunks")}

    def write_chunk(self, run_id: int, chunk: ChunkResult, specs: Sequence) -> None:
        """Store a finished chunk and all its points in one transaction.

        Parameters
        ----------
        run_id : int
            The current run.
        chunk : ChunkResult
            The worker's results.
        specs : sequence of PointSpec
            The chunk's points (used only if the worker did not encode the rows).
        """
        encoded = chunk.rows if chunk.rows is not None else encode_rows(
            chunk.chunk_id, chunk.points, specs)
        rows = [(r[0], r[1], run_id, *r[2:]) for r in encoded]
        with self._transaction():
            status = self.conn.execute("SELECT status FROM runs WHERE run_id = ?",
                                       (run_id,)).fetchone()
            if status is None or status[0] != "running":
                raise RunEndedError(f"run {run_id} is {status[0] if status else 'unknown'}; "
                                    f"chunk {chunk.chunk_id} is not stored")
            self.conn.execute(
                "INSERT INTO chunks VALUES (?, ?, ?, ?, ?, ?)",
                (chunk.chunk_id, run_id, len(chunk.points), chunk.elapsed_s, chunk.worker,
                 _now()))
            self.conn.executemany(
                "INSERT INTO points VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                rows)

    def _transaction(self):
        conn = self.conn

        class _Tx:
            def __enter__(self_inner):
                conn.execute("BEGIN IMMEDIATE")

            def __exit__(self_inner, typ, *rest):
                conn.execute("COMMIT" if typ is None else "ROLLBACK")
                return False

        return _Tx()

    # --- reading ------------------------------------------------------------------------
    def count(self, table: str) -> int:
        """Number of rows of ``table``."""
        if table not in ("points", "chunks", "runs"):
            raise ValueError(f"no table {table!r}")
        return int(self.conn.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0])

    def points(self, point_ids: Iterable[int] | None = None) -> list[dict[str, Any]]:
        """Stored points with their outputs, ordered by point id.

        Each entry holds ``point_id``, ``chunk_id``, ``run_id``, ``model``, ``design``,
        ``controller``, ``scenario``, ``axes``, ``params``, ``seed``, ``status``,
        ``error``, ``elapsed_s``, ``scalars`` (dict, NaN for null) and ``arrays``.
        """
        cur = self.conn.execute("SELECT * FROM points ORDER BY point_id")
        cols = [c[0] for c in cur.description]
        wanted = None if point_ids is None else set(point_ids)
        out = []
        for row in cur:
            d = dict(zip(cols, row))
            if wanted is not None and d["point_id"] not in wanted:
                continue
            d["axes"] = json.loads(d["axes"])
            d["params"] = json.loads(d["params"])
            d["scalars"] = {k: math.nan if v is None else v
                            for k, v in json.loads(d["scalars"]).items()}
            d["arrays"] = json.loads(d["arrays"])
            out.append(d)
        return out

    def integrity_problems(self) -> list[str]:
        """Consistency checks: empty if every chunk is complete and nothing dangles."""
        problems = []
        if self.conn.execute("PRAGMA integrity_check").fetchone()[0] != "ok":
            problems.append("sqlite integrity_check failed")
        for cid, n, m in self.conn.execute(
                "SELECT c.chunk_id, c.n_points, COUNT(p.point_id) FROM chunks c "
                "LEFT JOIN points p ON p.chunk_id = c.chunk_id GROUP BY c.chunk_id"):
            if n != m:
                problems.append(f"chunk {cid} records {n} points but {m} are stored")
        orphans = self.conn.execute(
            "SELECT COUNT(*) FROM points WHERE chunk_id NOT IN (SELECT chunk_id FROM chunks)"
        ).fetchone()[0]
        if orphans:
            problems.append(f"{orphans} points without their chunk")
        empty = self.conn.execute(
            "SELECT COUNT(*) FROM points WHERE status = 'ok' AND scalars = '{}' "
            "AND arrays = '{}'").fetchone()[0]
        if empty:
            problems.append(f"{empty} ok points without outputs")
        return problems
