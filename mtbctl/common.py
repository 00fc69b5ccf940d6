"""Options shared by every command and the glue from them to the plant.

Each command takes ``--model``, ``--preset``, ``--set NAME=VALUE`` (repeatable),
``--config FILE.toml``, ``--json``, ``--plot PATH`` and ``--out DIR`` where they make
sense; :func:`resolve_plant` turns the first four into a model and a parameter set, and
:func:`emit` prints either a rich table or JSON.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer
from rich.console import Console

from mtbctl.validate import (
    ForceOpt,
    about,
    input_file,
    model_name,
    nonnegative,
    output_dir,
    output_file,
)
from plant.atomic_io import dumps_json
from plant.errors import ParameterError, unknown_choice
from plant.friction import MU_FIT_LEVELS, mu_fit, mu_fit_slope
from plant.params import BrakeParams
from plant.presets import PRESETS, default_preset_name, preset
from plant.units import kmh_to_ms

if TYPE_CHECKING:  # the model layer (casadi) is imported when a command runs, not for
    from plant.symbolic import SymbolicModel  # its --help

__all__ = [
    "ConfigOpt",
    "DesignOpt",
    "ForceOpt",
    "JsonOpt",
    "ModelOpt",
    "MuLevelOpt",
    "OutOpt",
    "PlotOpt",
    "PresetOpt",
    "SetOpt",
    "SpeedOpt",
    "WideOpt",
    "console",
    "emit",
    "resolve_plant",
    "warn_unused_overrides",
]

console = Console()
err_console = Console(stderr=True)

ModelOpt = Annotated[
    str, typer.Option("--model", "-m", callback=model_name,
                      help="Model: single, double-series, double-parallel, ...")
]
PresetOpt = Annotated[
    str | None, typer.Option("--preset", help=f"Parameter preset ({', '.join(PRESETS)}); "
                             "default: the model's own (thesis-ch4 for single/double, "
                             "thesis-ch5-lever4 for four-magnet-lever, thesis-ch5-frame for "
                             "four-magnet).")
]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", "-s", help="Override a parameter, NAME=VALUE (repeatable)."),
]
ConfigOpt = Annotated[
    Path | None, typer.Option("--config", help="TOML file with parameter overrides.",
                              callback=input_file)
]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print JSON instead of tables.")]
WideOpt = Annotated[bool, typer.Option(
    "--wide", help="Print tables at their natural width (default: fit 80 columns).")]
#: Image files matplotlib writes (its format follows the suffix).
PLOT_SUFFIXES = (".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".tif", ".tiff", ".webp",
                 ".eps", ".ps")
PlotOpt = Annotated[Path | None, typer.Option(
    "--plot", help="Write a plot to this file (PNG; .pdf, .svg … by the suffix).",
    callback=output_file(PLOT_SUFFIXES))]
OutOpt = Annotated[Path | None, typer.Option("--out", help="Output directory.",
                                             callback=output_dir)]
DesignOpt = Annotated[
    str | None, typer.Option("--design", help="Passive design variant (original, d1, d2, d3 ...).")
]
SpeedOpt = Annotated[
    float | None, typer.Option("--speed-kmh", help="Vehicle speed in km/h (sets v).",
                               callback=nonnegative("km/h"))
]
MuLevelOpt = Annotated[
    str | None,
    typer.Option("--mu-level", help="Friction characteristic (2.3): high, mean or low; "
                 "mu and k_mu follow from it at the speed."),
]


def resolve_params(
    preset_name: str | None,
    sets: list[str] | None,
    config: Path | Mapping[str, Any] | None,
    speed_kmh: float | None = None,
    mu_level: str | None = None,
    model_name: str = "single",
) -> BrakeParams:
    """Preset, then config file, then ``--set`` overrides, then speed and friction level.

    Without a preset name the model's natural preset is used
    (:func:`plant.presets.default_preset_name`).

    ``speed_kmh`` sets ``v``. ``mu_level`` selects the fit (2.3): with the linear law the
    friction coefficient ``mu_G`` and slope ``k_mu`` are taken from the fit at ``v``;
    with the fit law it sets ``mu_level``.
    """
    preset_name = preset_name or default_preset_name(model_name)
    if preset_name not in PRESETS:
        raise unknown_choice("--preset", preset_name, PRESETS, error=ParameterError)
    params = preset(preset_name)
    if config is not None:
        params = params.with_overrides((), config)
    try:
        params = params.with_overrides(sets or ())
    except ParameterError as exc:
        for item in sets or ():  # name the override at fault
            try:
                params.with_overrides((item,))
            except ParameterError as one:
                raise ParameterError(f"--set {item}: {one}") from None
        raise ParameterError(f"--set {' '.join(sets or ())}: {exc}") from None
    if speed_kmh is not None:
        if not speed_kmh >= 0:  # also NaN; in km/h, as the user typed it
            raise ParameterError(f"--speed-kmh = {speed_kmh:g} km/h is out of range; "
                                 "expected a speed >= 0 km/h")
        params = params.replace(v=kmh_to_ms(speed_kmh))
    if mu_level is not None:
        if mu_level not in MU_FIT_LEVELS:
            raise unknown_choice("--mu-level", mu_level, MU_FIT_LEVELS, error=ParameterError)
        if params.friction_law == "linear":
            params = params.replace(
                mu_level=mu_level,
                mu_G=float(mu_fit(params.v, mu_level)),
                k_mu=float(mu_fit_slope(params.v, mu_level)),
            )
        else:
            params = params.replace(mu_level=mu_level)
    return params


def resolve_plant(
    model_name: str,
    preset_name: str | None,
    sets: list[str] | None,
    config: Path | None,
    design: str | None = None,
    speed_kmh: float | None = None,
    mu_level: str | None = None,
) -> tuple[SymbolicModel, BrakeParams]:
    """Return the model and parameter set the common options describe."""
    from plant.models import get_model

    params = resolve_params(preset_name, sets, config, speed_kmh, mu_level, model_name)
    with about(("--model", model_name), ("--design", design)):
        model = get_model(model_name, params, design=design or "original")
    warn_unused_overrides(model, params, preset(preset_name or default_preset_name(model_name)))
    return model, params


#: Fields consumed outside the model's expressions: the nominal input and the vehicle
#: mass of the optional vehicle DoF.
_USED_OUTSIDE = frozenset({"u_src", "m_veh"})


def warn_unused_overrides(model: SymbolicModel, params: BrakeParams, base: BrakeParams
                          ) -> list[str]:
    """Warn (stderr) about every numeric field changed from ``base`` that ``model`` does
    not use (:attr:`~plant.symbolic.SymbolicModel.used_params`); returns their names."""
    from plant.symbolic import PARAM_NAMES

    unused = [n for n in PARAM_NAMES if n in base.__dataclass_fields__
              and n not in _USED_OUTSIDE and n not in model.used_params
              and getattr(params, n) != getattr(base, n)]
    for n in unused:
        err_console.print(f"[bold yellow]warning:[/] model {model.name!r} does not use {n} "
                          f"(set to {getattr(params, n)!r}); the override has no effect",
                          highlight=False, soft_wrap=True)
    return unused


def emit(data: Any, as_json: bool, show: Callable[[Any], None]) -> None:
    """Print ``data`` as JSON (``as_json``) or through the ``show`` table printer.

    A result flagged ``valid: false`` (outside the model's range, :mod:`plant.validity`)
    also gets one warning line per problem on stderr.
    """
    if isinstance(data, dict) and data.get("valid") is False:
        for problem in data.get("validity_problems", []):
            err_console.print(f"[bold yellow]warning:[/] result outside the model's range: "
                              f"{problem}", highlight=False, soft_wrap=True)
    if as_json:
        sys.stdout.write(dumps_json(data) + "\n")
    else:
        show(data)
