"""How the command line reports errors: one line on stderr and exit code 2.

Every :class:`~plant.errors.MtbError` (bad option or parameter, bad input or output file,
missing steady state or limit cycle, simulation failure, missing optional dependency)
and the operating system's file errors are printed as ``error: <message>``; a missing
optional package names the extra to install. Other exceptions are bugs and keep their
traceback.

:class:`ErrorGroup` is the click group class of the ``mtbctl`` app: it applies this to
every command (also when the app is invoked in-process, e.g. by ``typer.testing``) and
sets the output policy of the command line: existing files are not replaced unless the
command got ``--force``.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import typer
from typer.core import TyperGroup

try:  # typer >= 0.26 carries its own copy of click (its command classes derive from it)
    from typer import _click as click
except ImportError:  # older typer runs on the click package
    import click  # type: ignore[no-redef]

from plant.errors import DependencyError, MtbError

__all__ = ["EXIT_BAD_INPUT", "OPTIONAL_EXTRAS", "ErrorGroup", "one_line", "reported_errors"]

EXIT_BAD_INPUT = 2
"""Exit code of every reported error."""

OPTIONAL_EXTRAS: dict[str, tuple[str, str]] = {
    "distributed": ("dask", "a Dask cluster (--dask-local, --scheduler)"),
    "dask": ("dask", "a Dask cluster (--dask-local, --scheduler)"),
}
"""Top-level module -> (pip extra, feature) of the optional dependencies."""


def one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (file errors name the path)."""
    if isinstance(exc, OSError) and not isinstance(exc, MtbError) and exc.filename:
        text = f"{exc.filename}: {exc.strerror or exc}"
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def _print(message: str) -> None:
    from rich.markup import escape

    from mtbctl.common import err_console

    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False,
                      soft_wrap=True)


@contextmanager
def reported_errors() -> Iterator[None]:
    """Turn project and file errors raised in the block into ``error: ...`` + exit 2."""
    try:
        yield
    except ModuleNotFoundError as exc:
        top = (exc.name or "").split(".")[0]
        if top not in OPTIONAL_EXTRAS:
            raise
        extra, feature = OPTIONAL_EXTRAS[top]
        _print(one_line(DependencyError(top, extra, feature)))
        raise typer.Exit(EXIT_BAD_INPUT) from None
    except (MtbError, FileNotFoundError, IsADirectoryError, NotADirectoryError,
            PermissionError, FileExistsError) as exc:
        _print(one_line(exc))
        raise typer.Exit(EXIT_BAD_INPUT) from None


class ErrorGroup(TyperGroup):
    """Root group: reports errors as one line and refuses to replace outputs without
    ``--force`` (see :mod:`plant.atomic_io`)."""

    def invoke(self, ctx: click.Context) -> Any:
        from plant.atomic_io import overwrite_policy  # numpy: not for a bare --help

        with overwrite_policy(False), reported_errors():
            return super().invoke(ctx)
