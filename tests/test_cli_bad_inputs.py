"""Every command answers bad input with one clean line and exit code 2.

The table (``tests/cli_bad_inputs.py``) holds at least five bad inputs per command:
non-finite, negative and zero numbers, empty lists, unknown names, missing files,
folders where files are expected, malformed TOML/JSON, JSON of the wrong shape, corrupt or
foreign SQLite stores, broken or foreign SB3 zips, policy files that do not fit, study
names that leave the studies folder and outputs that cannot be written. Each case must
exit with 2, print no traceback, and name the option (or field) and the value or path.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import typer.main
from click.testing import CliRunner

from mtbctl.cli import app

from .cli_bad_inputs import CASES, make_files

_COMMAND = typer.main.get_command(app)  # built once: the cases then take milliseconds


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    return make_files(tmp_path_factory.mktemp("bad-inputs"))


def _run(args: list[str], cwd: Path):
    here = os.getcwd()
    os.chdir(cwd)
    try:
        return CliRunner().invoke(_COMMAND, args, catch_exceptions=True)
    finally:
        os.chdir(here)


def test_table_covers_every_command():
    commands = {name for name in _COMMAND.commands if name != "study"}
    commands |= {f"study {n}" for n in _COMMAND.commands["study"].commands}
    counts = {c: sum(1 for cmd, *_ in CASES if cmd == c) for c in commands}
    assert {c: n for c, n in counts.items() if n < 5} == {}


@pytest.mark.parametrize(("command", "argv", "needles"), CASES,
                         ids=[f"{c}:{' '.join(a)}" for c, a, _ in CASES])
def test_bad_input_is_one_clean_error(command, argv, needles, files, tmp_path):
    args = [*command.split(), *(a.format(**files) for a in argv)]
    res = _run(args, tmp_path)
    text = res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), (
        f"{args}: raised {res.exception!r}")
    assert "Traceback" not in text, text
    assert res.exit_code == 2, f"{args}: exit {res.exit_code}\n{text}"
    low = text.lower()
    missing = [n for n in needles if n.lower() not in low]
    assert not missing, f"{args}: message does not name {missing}:\n{text}"
    # nothing was written into the working folder by a refused command
    assert list(tmp_path.iterdir()) == [], list(tmp_path.iterdir())
