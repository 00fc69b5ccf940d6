"""Options shared by every command and the glue from them to the plant.

Each command takes ``--model``, ``--preset``, ``--set NAME=VALUE`` (repeatable),
``--config FILE.toml``, ``--json``, ``--plot PATH`` and ``--out DIR`` where they make
sense; :func:`resolve_plant` turns the first four into a model and a parameter set, and
:func:`emit` prints either a rich table or JSON.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console

from mtbctl.io import to_jsonable
from plant.models import get_model
from plant.params import BrakeParams
from plant.presets import PRESETS, preset
from plant.symbolic import SymbolicModel

__all__ = [
    "ConfigOpt",
    "JsonOpt",
    "ModelOpt",
    "OutOpt",
    "PlotOpt",
    "PresetOpt",
    "SetOpt",
    "console",
    "emit",
    "resolve_plant",
]

console = Console()
err_console = Console(stderr=True)

ModelOpt = Annotated[
    str, typer.Option("--model", "-m", help="Model: single, double-series, double-parallel, ...")
]
PresetOpt = Annotated[
    str, typer.Option("--preset", help=f"Parameter preset ({', '.join(PRESETS)}).")
]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", "-s", help="Override a parameter, NAME=VALUE (repeatable)."),
]
ConfigOpt = Annotated[
    Path | None, typer.Option("--config", help="TOML file with parameter overrides.")
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")]
PlotOpt = Annotated[Path | None, typer.Option("--plot", help="Write a plot to this PNG file.")]
OutOpt = Annotated[Path | None, typer.Option("--out", help="Output directory.")]


def resolve_params(
    preset_name: str, sets: list[str] | None, config: Path | None
) -> BrakeParams:
    """Preset, then config file, then ``--set`` overrides."""
    return preset(preset_name).with_overrides(sets or (), config)


def resolve_plant(
    model_name: str, preset_name: str, sets: list[str] | None, config: Path | None
) -> tuple[SymbolicModel, BrakeParams]:
    """Return the model and parameter set the common options describe."""
    params = resolve_params(preset_name, sets, config)
    return get_model(model_name, params), params


def emit(data: Any, as_json: bool, show: Callable[[Any], None]) -> None:
    """Print ``data`` as JSON (``as_json``) or through the ``show`` table printer."""
    if as_json:
        sys.stdout.write(json.dumps(to_jsonable(data), indent=2) + "\n")
    else:
        show(data)
