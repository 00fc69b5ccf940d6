"""Atomic file output (no dependency on ``mtbctl``).

Files are written to a temporary file beside the target and renamed onto it, so an
interrupted save never leaves a partial or corrupted file under the final name. This is
the one implementation; :mod:`mtbctl.io` builds its text/JSON/figure writers on it.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["atomic_target", "atomic_write_json", "atomic_write_text", "to_jsonable"]


@contextmanager
def atomic_target(target: str | Path, overwrite: bool = True) -> Iterator[Path]:
    """Yield a temporary path beside ``target``; rename it onto ``target`` on success.

    Parameters
    ----------
    target : path
        Final file name; its parent directory is created if needed.
    overwrite : bool
        If False and ``target`` exists, raise FileExistsError before writing anything.
    """
    target = Path(target)
    if not overwrite and target.exists():
        raise FileExistsError(f"{target} exists; pass --force to overwrite it")
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix or ".tmp",
                               dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp creates 0600; give the final file the permissions a plain open() would.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(target: str | Path, text: str, overwrite: bool = True) -> Path:
    """Write ``text`` (UTF-8) to ``target`` atomically and return the path."""
    with atomic_target(target, overwrite) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(target)


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, tuples, paths and complex numbers for ``json``.

    Non-finite floats become ``None`` (JSON has no NaN).
    """
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return to_jsonable(obj.item())
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, complex):
        return {"re": obj.real, "im": obj.imag}
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def atomic_write_json(target: str | Path, data: Any, overwrite: bool = True) -> Path:
    """Write ``data`` as indented JSON to ``target`` atomically."""
    return atomic_write_text(target, json.dumps(to_jsonable(data), indent=2) + "\n", overwrite)
