"""``mtbctl params``: show a parameter set with units, ranges and derived values."""

from __future__ import annotations

import typer
from rich.table import Table

from mtbctl.common import (
    ConfigOpt,
    JsonOpt,
    MuLevelOpt,
    PresetOpt,
    SetOpt,
    SpeedOpt,
    console,
    emit,
    resolve_params,
)
from plant.params import CHOICE_FIELDS, FIELD_SPECS


def register(app: typer.Typer) -> None:
    """Add the ``params`` command to ``app``."""

    @app.command("params")
    def params_cmd(
        preset: PresetOpt = "thesis-ch4",
        set_: SetOpt = None,
        config: ConfigOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        json_: JsonOpt = False,
    ) -> None:
        """Show the parameters (after overrides) with units, ranges and derived values."""
        p = resolve_params(preset, set_, config, speed_kmh, mu_level)
        data = {"preset": preset, "params": p.to_dict(), "derived": p.derived_dict()}

        def show(d):
            table = Table(title=f"parameters ({preset})")
            for col in ("name", "value", "unit", "range / choices", "meaning"):
                table.add_column(col)
            for name, value in d["params"].items():
                if name in FIELD_SPECS:
                    spec = FIELD_SPECS[name]
                    table.add_row(name, f"{value}", spec.unit, spec.range_text(), spec.doc)
                else:
                    table.add_row(name, str(value), "", " | ".join(CHOICE_FIELDS[name]), "")
            for name, value in d["derived"].items():
                table.add_row(f"[dim]{name}[/]", f"{value:.6g}", "", "", "derived")
            console.print(table)

        emit(data, json_, show)
