"""Atomic file output and the one JSON encoder (no dependency on ``mtbctl``).

Files are written to a temporary file beside the target and renamed onto it, so an
interrupted save never leaves a partial or corrupted file under the final name. This is
the one implementation; every writer of the project (text, JSON, figures, archives) goes
through :func:`atomic_target`.

Rules (documented for users in docs/cli.md, "Output files"):

* an existing file is replaced only if overwriting is allowed: ``overwrite=True``, or
  ``overwrite=None`` (the default) and the current policy (:func:`overwrite_policy`) allows
  it. The library's policy allows it; the command line refuses unless ``--force`` is given;
* a folder is never replaced by a file;
* temporary files are named ``.NAME.PID.RANDOM.mtbctl-tmp``; one left behind by an
  interrupted run (its process no longer exists) is removed by the next write of ``NAME``;
* folders the write had to create are removed again if the write fails.

JSON: :func:`to_jsonable` converts numpy values, tuples, paths, complex numbers and
dataclasses; non-finite floats become ``null`` (JSON has no NaN or infinity), so every
JSON file and every ``--json`` output of the project is strict JSON.
"""

from __future__ import annotations

import contextvars
import dataclasses
import errno
import json
import math
import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from plant.errors import OutputExistsError, OutputPathError

__all__ = [
    "TMP_SUFFIX",
    "atomic_savefig",
    "atomic_target",
    "atomic_write_json",
    "atomic_write_text",
    "dumps_json",
    "overwrite_policy",
    "remove_stale_temporaries",
    "to_jsonable",
]

TMP_SUFFIX = ".mtbctl-tmp"
"""Suffix of the temporary files of :func:`atomic_target`."""

_OVERWRITE: contextvars.ContextVar[bool] = contextvars.ContextVar("mtbctl_overwrite",
                                                                  default=True)


@contextmanager
def overwrite_policy(allowed: bool) -> Iterator[None]:
    """Within the block, writes with ``overwrite=None`` replace files only if ``allowed``."""
    token = _OVERWRITE.set(bool(allowed))
    try:
        yield
    finally:
        _OVERWRITE.reset(token)


def set_overwrite_policy(allowed: bool) -> None:
    """Set the policy of :func:`overwrite_policy` for the rest of this context."""
    _OVERWRITE.set(bool(allowed))


def overwrite_allowed() -> bool:
    """The current policy for writes with ``overwrite=None``."""
    return _OVERWRITE.get()


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(target: str | Path) -> list[Path]:
    """Remove temporary files of ``target`` left by dead processes; return them."""
    target = Path(target)
    removed: list[Path] = []
    if not target.parent.is_dir():
        return removed
    for tmp in target.parent.glob(f".{target.name}.*{TMP_SUFFIX}"):
        parts = tmp.name[len(target.name) + 2:].split(".")
        try:
            pid = int(parts[0])
        except (ValueError, IndexError):
            continue
        if not _pid_alive(pid):
            tmp.unlink(missing_ok=True)
            removed.append(tmp)
    return removed


def _missing_parents(folder: Path) -> list[Path]:
    """Folders of ``folder``'s chain (itself included) that do not exist, deepest first."""
    out = []
    p = folder
    while not p.exists() and p != p.parent:
        out.append(p)
        p = p.parent
    return out


def check_writable(target: str | Path, overwrite: bool | None = None) -> Path:
    """Raise :class:`OutputPathError` if ``target`` cannot be written as a file.

    Checks, without writing anything: ``target`` is not a folder; it does not exist unless
    overwriting is allowed; its nearest existing ancestor is a writable folder.
    """
    target = Path(target)
    allowed = overwrite_allowed() if overwrite is None else overwrite
    if target.is_dir():
        raise OutputPathError(target, "is a folder; expected a file name")
    if target.exists() and not allowed:
        raise OutputExistsError(target, "exists; pass --force to overwrite it")
    p = target.parent
    while not p.exists() and p != p.parent:
        p = p.parent
    if not p.is_dir():
        raise OutputPathError(target, f"cannot create it: {p} is a file, not a folder")
    if not os.access(p, os.W_OK | os.X_OK):
        raise OutputPathError(target, f"cannot write into the folder {p} (permission denied)")
    return target


@contextmanager
def atomic_target(target: str | Path, overwrite: bool | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    Parameters
    ----------
    target : path
        Final file name; its parent folders are created if needed (and removed again if
        the write fails).
    overwrite : bool, optional
        Replace an existing ``target``. ``None`` follows :func:`overwrite_policy`.

    Raises
    ------
    OutputPathError
        ``target`` is a folder, exists and may not be replaced, or its folder cannot be
        created or written.
    """
    target = Path(target)
    check_writable(target, overwrite)
    created = _missing_parents(target.parent)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(target, f"cannot create its folder: {exc.strerror}") from None
    remove_stale_temporaries(target)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.",
                                   suffix=TMP_SUFFIX, dir=target.parent)
    except OSError as exc:
        _remove_empty(created)
        raise OutputPathError(target, f"cannot write: {exc.strerror}") from None
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp creates 0600; give the final file the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        if target.is_dir():
            raise OutputPathError(target, "is a folder; expected a file name")
        os.replace(tmp, target)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        _remove_empty(created)
        if isinstance(exc, OSError) and not isinstance(exc, OutputPathError) and exc.errno in (
                errno.ENOSPC, errno.EACCES, errno.EROFS, errno.EDQUOT, errno.EISDIR):
            raise OutputPathError(target, f"cannot write: {exc.strerror}") from None
        raise


def _remove_empty(folders: list[Path]) -> None:
    for folder in folders:  # deepest first
        try:
            folder.rmdir()
        except OSError:
            return


def atomic_write_text(target: str | Path, text: str, overwrite: bool | None = None) -> Path:
    """Write ``text`` (UTF-8) to ``target`` atomically and return the path."""
    with atomic_target(target, overwrite) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(target)


def atomic_write_bytes(target: str | Path, data: bytes, overwrite: bool | None = None) -> Path:
    """Write ``data`` to ``target`` atomically and return the path."""
    with atomic_target(target, overwrite) as tmp:
        tmp.write_bytes(data)
    return Path(target)


def atomic_savefig(fig, target: str | Path, overwrite: bool | None = None, **kwargs) -> Path:
    """Save a matplotlib figure atomically (format from the target's suffix)."""
    target = Path(target)
    with atomic_target(target, overwrite) as tmp:
        fig.savefig(tmp, format=target.suffix.lstrip(".") or "png", **kwargs)
    return target


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, tuples, named tuples, dataclasses, paths and complex
    numbers for ``json``.

    Non-finite floats become ``None`` (JSON has no NaN or infinity).
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, tuple) and hasattr(obj, "_fields"):
        return {k: to_jsonable(v) for k, v in obj._asdict().items()}  # type: ignore[attr-defined]
    if isinstance(obj, list | tuple | set | frozenset):
        return [to_jsonable(v) for v in obj]
    np = sys.modules.get("numpy")  # not imported: no numpy objects (fast CLI start-up)
    if np is not None and isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if np is not None and isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, complex):
        return {"re": to_jsonable(obj.real), "im": to_jsonable(obj.imag)}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    return obj


def dumps_json(data: Any, indent: int | None = 2, **kwargs) -> str:
    """Strict JSON text of ``data`` (through :func:`to_jsonable`; never NaN/Infinity)."""
    return json.dumps(to_jsonable(data), indent=indent, allow_nan=False, **kwargs)


def atomic_write_json(target: str | Path, data: Any, overwrite: bool | None = None) -> Path:
    """Write ``data`` as indented strict JSON to ``target`` atomically."""
    return atomic_write_text(target, dumps_json(data) + "\n", overwrite)


MANIFEST_NAME = ".mtbctl-written.json"
"""File in an output folder listing the files the tool wrote there (relative paths)."""


def written_files(folder: str | Path) -> set[str]:
    """Files (relative to ``folder``) that an earlier run of the tool wrote there."""
    path = Path(folder) / MANIFEST_NAME
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return set()
    files = data.get("files", []) if isinstance(data, dict) else []
    return {str(f) for f in files if isinstance(f, str)}


def record_written(folder: str | Path, names: set[str] | list[str]) -> None:
    """Add ``names`` (relative to ``folder``) to the folder's manifest of written files."""
    folder = Path(folder)
    files = sorted(written_files(folder) | {str(n) for n in names})
    atomic_write_text(folder / MANIFEST_NAME,
                      json.dumps({"files": files}, indent=1) + "\n", overwrite=True)


def owned_write(folder: str | Path, name: str) -> bool | None:
    """``overwrite`` argument for writing ``folder/name``: True if the tool wrote that
    file before (regenerating its own output), else None (the current policy)."""
    return True if name in written_files(folder) else None
