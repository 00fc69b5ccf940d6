"""The ``mtbctl`` command line.

Commands live in :mod:`mtbctl.commands`, one module per command group, each with a
``register(app)`` function; this module only assembles them and turns the plant's typed
errors into a one-line message and exit code 2 (:mod:`mtbctl.cli_errors`).

The command modules import the plant, casadi and python-control, which takes seconds, so
they are imported only when one of their commands runs (or its own ``--help`` is asked
for): ``mtbctl --help`` lists the commands from :data:`COMMANDS` alone. A test checks
that every entry there names a command its module registers, with the same summary.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, MutableMapping
from typing import Any

import typer
import typer.core

try:  # typer >= 0.26 carries its own copy of click (its command classes derive from it)
    from typer import _click as click
except ImportError:  # older typer runs on the click package
    import click  # type: ignore[no-redef]

from mtbctl import __version__
from mtbctl.cli_errors import ErrorGroup

__all__ = ["COMMANDS", "COMMAND_MODULES", "app", "main"]

COMMANDS: dict[str, tuple[str, str]] = {
    "params": ("params", "Show the parameters (after overrides) with units, ranges and "
               "derived values."),
    "eig": ("analysis", "Steady state, labelled eigenvalues, thesis coefficients and "
            "criteria."),
    "boundary": ("analysis", "Stability borders along one parameter (bracket + brentq on "
                 "a criterion)."),
    "rootlocus": ("analysis", "Root locus over one parameter with continuous, labelled "
                  "tracks."),
    "map": ("analysis", "Stability map over two parameters (vectorised; progress bar on "
            "large maps)."),
    "demo": ("demo", "Write the demo report into --out (default mtbctl-out/)."),
    "reproduce": ("reproduce", "Run every thesis reproduction and write the \"thesis vs "
                  "mtbctl\" report."),
    "decompose": ("decompose", "Split the linearisation into one quarter model per sign "
                  "pattern and check it."),
    "simulate": ("timedomain", "Integrate the model from rest with a voltage step (thesis "
                 "Fig. 4.5)."),
    "brake": ("timedomain", "Braking manoeuvre to standstill with mu(v) from the fit "
              "(2.3)."),
    "limitcycle": ("timedomain", "Converge the limit cycle (shooting), its amplitudes, "
                   "phases, Floquet multipliers."),
    "energy": ("timedomain", "Energy balance (4.21)-(4.34) over one period of the limit "
               "cycle."),
    "hopf": ("timedomain", "Hopf points along a parameter, Lyapunov coefficient, periodic "
             "branch."),
    "design": ("control", "Design an LQR, LQG or gain-scheduled controller; print gains, "
               "poles, margins."),
    "evaluate": ("control", "Run controllers on scenarios (nonlinear) against the "
                 "uncontrolled baseline."),
    "export": ("control", "Export controller gains with metadata as JSON, MATLAB .mat or "
               "C header."),
    "train": ("rl", "Train an RL damping policy and export it (no pickle at the "
              "deployment end)."),
    "export-policy": ("rl", "Export an SB3 model to policy.npz/.json and policy.h."),
    "modes": ("frame", "Labelled eigenvalues of the four-magnet frame model in its braking "
              "state."),
    "contacts": ("frame", "Contact status and normal forces of the magnet–rail contacts."),
    "designs": ("frame", "Compare passive design variants: brake force, normal force, "
                "mode real parts."),
    "study": ("study", "Declarative parameter studies: run, resume, report."),
    "optimize": ("optimize", "Optimise a passive design over an envelope; Pareto front brake "
                 "force vs margin."),
    "campbell": ("views", "Campbell diagram: frequency and damping of every labelled mode "
                 "against speed."),
    "loop": ("views", "Bode, Nyquist and sensitivity of a designed controller's loop "
             "(python-control)."),
    "compare": ("views", "Compare a measured braking run with a simulation: RMS and PSD "
                "peak per window."),
}
"""Command name -> (module under mtbctl.commands, one-line summary for ``--help``)."""

COMMAND_MODULES: tuple[str, ...] = tuple(dict.fromkeys(m for m, _ in COMMANDS.values()))
"""Modules under mtbctl.commands whose ``register(app)`` adds commands."""

_LOADED: dict[str, click.Command] = {}


def _no_metavar(opt: Any) -> None:
    if getattr(opt, "is_flag", False) and getattr(opt, "metavar", "") is None:
        opt.metavar = ""


def _hide_flag_metavars(cmd: click.Command) -> None:
    """No ``<bool>`` placeholder after an on/off flag (it takes no value)."""
    for param in cmd.params:
        _no_metavar(param)
    get_help_option = cmd.get_help_option

    def help_option(ctx: click.Context) -> typer.core.TyperOption | None:
        opt = get_help_option(ctx)
        _no_metavar(opt)
        return opt

    cmd.get_help_option = help_option  # type: ignore[method-assign]
    for sub in getattr(cmd, "commands", {}).values():
        _hide_flag_metavars(sub)


def load_module_commands(module: str) -> dict[str, click.Command]:
    """Import ``mtbctl.commands.<module>`` and return the click commands it registers."""
    sub = typer.Typer(add_completion=False, pretty_exceptions_enable=False,
                      rich_markup_mode="markdown")

    @sub.callback()
    def _unused() -> None:  # a callback keeps typer from collapsing a single command
        """Sub-application holder."""

    importlib.import_module(f"mtbctl.commands.{module}").register(sub)
    group = typer.main.get_group(sub)
    commands = dict(group.commands)
    for cmd in commands.values():
        _hide_flag_metavars(cmd)
    return commands


def load_command(name: str) -> click.Command | None:
    """The click command ``name``, importing its module on first use."""
    if name not in COMMANDS:
        return None
    if name not in _LOADED:
        _LOADED.update(load_module_commands(COMMANDS[name][0]))
    return _LOADED.get(name)


class LazyCommands(MutableMapping):
    """``group.commands`` of the root group: the names of :data:`COMMANDS`, each command
    imported only when it is looked up (iterating yields names and imports nothing)."""

    def __getitem__(self, name: str) -> click.Command:
        cmd = load_command(name)
        if cmd is None:
            raise KeyError(name)
        return cmd

    def __setitem__(self, name: str, cmd: click.Command) -> None:
        _LOADED[name] = cmd

    def __delitem__(self, name: str) -> None:
        raise TypeError("the root commands are fixed by mtbctl.cli.COMMANDS")

    def __iter__(self) -> Iterator[str]:
        return iter(COMMANDS)

    def __len__(self) -> int:
        return len(COMMANDS)


class LazyGroup(ErrorGroup):
    """Root group: lists commands from :data:`COMMANDS`, imports one when it runs; errors
    and the output policy as :class:`mtbctl.cli_errors.ErrorGroup`."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        if ctx.resilient_parsing or getattr(ctx, "_mtbctl_listing", False):
            if cmd_name in COMMANDS:
                return typer.core.TyperCommand(cmd_name, help=COMMANDS[cmd_name][1])
            return None
        return load_command(cmd_name)

    def format_help(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """Plain click layout for the root help: typer's rich layout imports rich's
        Markdown and Pygments (~0.3 s), more than the whole rest of ``mtbctl --help``.
        Each command's own ``--help`` keeps the rich layout."""
        formatter.write_usage(ctx.command_path, "[OPTIONS] COMMAND [ARGS]...")
        formatter.write_paragraph()
        with formatter.indentation():
            formatter.write_text(self.help or "")
        with formatter.section("Options"):
            formatter.write_dl([("--help", "Show this message and exit.")])
        with formatter.section("Commands"):
            formatter.write_dl([(name, summary) for name, (_, summary) in COMMANDS.items()])
        formatter.write_paragraph()
        formatter.write_text("Run 'mtbctl COMMAND --help' for the options of a command.")

    def parse_args(self, ctx: click.Context, args: list[str]) -> list[str]:
        if not args and not ctx.resilient_parsing:  # bare ``mtbctl``: the help
            typer.echo(ctx.get_help(), color=ctx.color)
            ctx.exit(0)
        return super().parse_args(ctx, args)

    def get_help_option(self, ctx: click.Context) -> typer.core.TyperOption | None:
        opt = super().get_help_option(ctx)
        _no_metavar(opt)
        return opt

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.commands = LazyCommands()


app = typer.Typer(
    name="mtbctl",
    help="Magnetic track brake plant, stability analysis, simulation and active damping.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    cls=LazyGroup,
)



def _print_version(value: bool) -> None:
    if value:
        typer.echo(f"mtbctl {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_print_version,
                                 is_eager=True, help="Print the version and exit."),
) -> None:
    """Magnetic track brake plant, stability analysis, simulation and active damping."""


def main(argv: list[str] | None = None) -> None:
    """Entry point of the console script (errors: see :mod:`mtbctl.cli_errors`)."""
    app(args=argv, standalone_mode=True)
