"""Run the ``mtbctl`` entry point in-process and return its exit code."""

from __future__ import annotations

from collections.abc import Sequence


def run_cli(argv: Sequence[str]) -> int:
    """``mtbctl.cli.main(argv)``'s exit code (0 when it returns normally)."""
    from mtbctl.cli import main

    try:
        main(list(argv))
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0
