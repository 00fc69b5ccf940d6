"""Option callbacks that validate command-line values before any work starts.

Every command declares its numeric, list and path options with one of these callbacks,
e.g. ``typer.Option("--t-end", callback=positive("s"))``; a bad value then stops the
command with one line ``error: --t-end = inf s must be a finite number`` and exit code 2
(the checks are those of :mod:`plant.validation`, in the option's own units).

Paths: :func:`output_file` / :func:`output_dir` refuse an output that cannot be written
(a folder where a file is expected, a file where a folder is expected, a parent that is a
file, an unwritable folder) and an existing output file unless ``--force``
(:data:`ForceOpt`, processed first); :func:`input_file` refuses a missing file or a folder.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer

from plant.atomic_io import check_writable, overwrite_allowed, set_overwrite_policy
from plant.errors import (
    InputFileError,
    MtbError,
    OutputPathError,
    ParameterError,
    unknown_choice,
)
from plant.validation import check_count, check_finite, check_interval

__all__ = [
    "ForceOpt",
    "about",
    "check_earlier_run",
    "check_input_file",
    "count",
    "finite",
    "input_file",
    "interval",
    "model_name",
    "nonnegative",
    "option_name",
    "output_dir",
    "output_file",
    "positive",
    "probability",
]


def option_name(param: Any) -> str:
    """``--long-name`` of a click parameter (or its metavar for arguments)."""
    opts = [o for o in getattr(param, "opts", ()) if o.startswith("--")]
    if opts:
        return max(opts, key=len)
    return (getattr(param, "human_readable_name", None) or str(param.name)).upper()


def _each(value: Any, check: Callable[[Any], Any]) -> Any:
    if value is None:
        return None
    if isinstance(value, list | tuple):
        return type(value)(check(v) for v in value)
    return check(value)


def finite(unit: str = "", lo: float | None = None, hi: float | None = None,
           lo_open: bool = False, hi_open: bool = False) -> Callable:
    """Callback: the value is a finite number in [lo, hi] (``None`` passes)."""

    def callback(param: typer.CallbackParam, value: Any) -> Any:
        name = option_name(param)
        return _each(value, lambda v: check_finite(name, v, unit, lo, hi, lo_open, hi_open))

    return callback


def positive(unit: str = "") -> Callable:
    """Callback: finite and > 0."""
    return finite(unit, lo=0.0, lo_open=True)


def nonnegative(unit: str = "") -> Callable:
    """Callback: finite and >= 0."""
    return finite(unit, lo=0.0)


def probability() -> Callable:
    """Callback: finite in [0, 1]."""
    return finite("", lo=0.0, hi=1.0)


def count(lo: int = 1, hi: int | None = None) -> Callable:
    """Callback: a whole number in [lo, hi] (``None`` passes)."""

    def callback(param: typer.CallbackParam, value: Any) -> Any:
        name = option_name(param)
        return _each(value, lambda v: check_count(name, v, lo, hi))

    return callback


def model_name(param: typer.CallbackParam, value: str | None) -> str | None:
    """Callback: a registered model name (:data:`plant.models.MODEL_NAMES`)."""
    if value is None:
        return None
    from plant.models import MODEL_NAMES

    if value not in MODEL_NAMES:
        raise unknown_choice(option_name(param), value, MODEL_NAMES, error=ParameterError)
    return value


def interval(unit: str = "") -> Callable:
    """Callback for a ``LO HI`` pair: both finite and LO < HI."""

    def callback(param: typer.CallbackParam, value: Any) -> Any:
        if value is None:
            return None
        return check_interval(option_name(param), value[0], value[1], unit)

    return callback


def _force_callback(value: bool) -> bool:
    set_overwrite_policy(bool(value))
    return value


ForceOpt = Annotated[bool, typer.Option(
    "--force", help="Replace output files that exist (default: refuse).",
    is_eager=True, callback=_force_callback)]
"""``--force``: allow this command to replace existing output files."""


def output_file(suffixes: tuple[str, ...] = ()) -> Callable:
    """Callback: the path can be written as a file (and is new, unless ``--force``)."""

    def callback(param: typer.CallbackParam, value: Path | None) -> Path | None:
        if value is None:
            return None
        name = option_name(param)
        path = Path(value)
        if suffixes and path.suffix.lower() not in suffixes:
            raise ParameterError(f"{name} {path}: expected a file ending in "
                                 f"{', '.join(suffixes)}")
        try:
            check_writable(path, overwrite_allowed())
        except OutputPathError as exc:
            raise type(exc)(exc.path, exc.reason, name) from None
        return path

    return callback


def output_dir(param: typer.CallbackParam, value: Path | None) -> Path | None:
    """Callback: the path is a folder or can be created as one."""
    if value is None:
        return None
    name = option_name(param)
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise OutputPathError(path, "is a file; expected a folder", name)
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    if not p.is_dir():
        raise OutputPathError(path, f"cannot create it: {p} is a file, not a folder", name)
    try:
        check_writable(p / ".mtbctl-probe", True)
    except OutputPathError:
        raise OutputPathError(path, f"cannot write into the folder {p}", name) from None
    return path


def input_file(param: typer.CallbackParam, value: Path | None) -> Path | None:
    """Callback: the path names an existing, readable file."""
    if value is None:
        return None
    return check_input_file(value, option_name(param))


def check_input_file(path: str | Path, option: str | None = None) -> Path:
    """Return ``path`` if it is an existing readable file, else :class:`InputFileError`."""
    p = Path(path)
    if not p.exists():
        raise InputFileError(p, "does not exist", option)
    if p.is_dir():
        raise InputFileError(p, "is a folder; expected a file", option)
    try:
        with open(p, "rb"):
            pass
    except OSError as exc:
        raise InputFileError(p, f"cannot be read ({exc.strerror})", option) from None
    return p


@contextmanager
def about(*options: tuple[str, Any]) -> Iterator[None]:
    """Name the option whose value a project error in the block is about.

    A :class:`~plant.errors.MtbError` whose message quotes the value of one of
    ``options`` (``("--param", "nope")``) and does not already name an option is raised
    again as ``--param 'nope': <message>``.
    """
    try:
        yield
    except MtbError as exc:
        text = str(exc)
        if not text.startswith("--") and not any(opt in text for opt, _ in options):
            for opt, value in options:
                if value is None:
                    continue
                values = value if isinstance(value, list | tuple) else (value,)
                for v in values:
                    if v is not None and (repr(str(v)) in text or f'"{v}"' in text):
                        raise ParameterError(f"{opt} {str(v)!r}: {text}") from None
        raise


def check_earlier_run(folder: Path | None, markers: tuple[str, ...], option: str = "--out"
                      ) -> None:
    """Refuse an output folder that holds the result of an earlier run, unless ``--force``.

    ``markers`` are the file names (relative to ``folder``) the command writes; one of
    them existing means the run would replace files, which needs ``--force``. Checked
    before any work, so that a long run does not stop at its first write.
    """
    if folder is None or overwrite_allowed() or not Path(folder).is_dir():
        return
    found = [m for m in markers if (Path(folder) / m).exists()]
    if found:
        raise OutputPathError(folder, f"holds {', '.join(found)} of an earlier run; pass "
                              "--force to replace its files or choose another folder", option)
