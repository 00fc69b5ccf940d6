"""The ``mtbctl`` command line.

Commands live in :mod:`mtbctl.commands`, one module per command group, each with a
``register(app)`` function; this module only assembles them and turns the plant's typed
errors into a one-line message and exit code 2 (:mod:`mtbctl.cli_errors`).
"""

from __future__ import annotations

import importlib

import typer

from mtbctl.cli_errors import ErrorGroup

__all__ = ["COMMAND_MODULES", "app", "main"]

app = typer.Typer(
    name="mtbctl",
    help="Magnetic track brake plant, stability analysis, simulation and active damping.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    cls=ErrorGroup,
)



@app.callback()
def _root() -> None:
    """Magnetic track brake plant, stability analysis, simulation and active damping."""


COMMAND_MODULES: tuple[str, ...] = (
    "params",
    "analysis",
    "demo",
    "reproduce",
    "decompose",
    "timedomain",
    "control",
    "rl",
    "study",
    "frame",
    "optimize",
)
"""Modules under mtbctl.commands whose ``register(app)`` adds commands."""

for _mod in COMMAND_MODULES:
    importlib.import_module(f"mtbctl.commands.{_mod}").register(app)


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script (errors: see :mod:`mtbctl.cli_errors`)."""
    app(args=argv, standalone_mode=True)
