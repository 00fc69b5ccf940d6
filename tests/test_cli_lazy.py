"""The root command line lists commands without importing them (fast ``--help``)."""

from __future__ import annotations

import ast
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from mtbctl.cli import COMMAND_MODULES, COMMANDS, app, load_module_commands

runner = CliRunner()

HEAVY = ("plant.models", "casadi", "control", "scipy", "matplotlib", "mtbctl.commands",
         "numpy", "torch", "stable_baselines3", "gymnasium", "envs", "controllers",
         "rich", "pandas")
"""Modules ``mtbctl --help`` must not import (start-up time; checked in a subprocess
through ``sys.modules``, not by a clock: experiments/benchmarks/cli_startup.py
measures the time)."""


def _first_paragraph(text: str) -> str:
    return " ".join(text.strip().split("\n\n")[0].split())


@pytest.mark.parametrize("module", COMMAND_MODULES)
def test_command_table_matches_modules(module):
    """Every command a module registers is listed, under that module, with its summary."""
    registered = load_module_commands(module)
    listed = {n for n, (m, _) in COMMANDS.items() if m == module}
    assert set(registered) == listed
    for name, cmd in registered.items():
        assert _first_paragraph(cmd.help or "") == COMMANDS[name][1], name


def test_root_help_imports_no_command_module():
    code = ("import sys\nfrom mtbctl.cli import main\ntry:\n    main(['--help'])\n"
            "except SystemExit:\n    pass\n"
            f"print(sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r} "
            f"or any(m.startswith(h) for h in {HEAVY!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"
    for name in COMMANDS:
        assert name in out


def test_root_help_imports_only_the_error_types_of_the_plant():
    code = ("import sys\nfrom mtbctl.cli import main\ntry:\n    main(['--help'])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('plant', 'mtbctl')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    mods = set(ast.literal_eval(out.strip().splitlines()[-1]))
    assert mods <= {"plant", "plant.errors", "mtbctl", "mtbctl.cli", "mtbctl.cli_errors"}


def test_flags_have_no_type_placeholder():
    res = runner.invoke(app, ["demo", "--help"])
    assert res.exit_code == 0
    assert "<bool>" not in res.output
    res = runner.invoke(app, ["study", "--help"])
    assert "<bool>" not in res.output


def test_unknown_command_suggests():
    res = runner.invoke(app, ["eigx"])
    assert res.exit_code == 2
    assert "eig" in res.output


def test_cli_runs_without_the_click_package():
    """typer (>= 0.26) carries its own click and does not install the click package; the
    command line must not need it (root help, a command's help, shell completion)."""
    code = ("import sys\nsys.modules['click'] = None  # import click -> ImportError\n"
            "from mtbctl.cli import main\n"
            "for argv in (['--help'], ['params', '--help']):\n"
            "    try:\n        main(argv)\n    except SystemExit as e:\n"
            "        assert e.code in (0, None), (argv, e.code)\n"
            "print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "ok"
    assert "Usage" in out.stdout


def test_command_help_imports_no_numerics():
    """``mtbctl params --help`` imports its command module and the parameter tables, not
    numpy, casadi or the model layer (they load when a command runs)."""
    code = ("import sys\nfrom mtbctl.cli import main\ntry:\n    main(['params', '--help'])\n"
            "except SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('numpy', 'casadi', 'scipy', 'control', 'matplotlib') "
            "or m in ('plant.models', 'plant.symbolic', 'plant.lever')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert "--template" in out
    assert out.strip().splitlines()[-1] == "[]"
