"""``mtbctl params``: show a parameter set with units, ranges and derived values."""

from __future__ import annotations

import sys
from typing import Annotated

import typer

from mtbctl.common import (
    ConfigOpt,
    JsonOpt,
    ModelOpt,
    MuLevelOpt,
    PresetOpt,
    SetOpt,
    SpeedOpt,
    WideOpt,
    console,
    emit,
    resolve_params,
)
from mtbctl.tables import Col, print_table
from plant.params import CHOICE_FIELDS, FIELD_SPECS, TEXT_FIELDS
from plant.presets import default_preset_name

#: Unit and meaning of the derived values (BrakeParams.derived_dict).
DERIVED: dict[str, tuple[str, str]] = {
    "I_MG0": ("kg m^2", "lever inertia m_MG a^2"),
    "c_rot": ("N m/rad", "rotational stiffness C_rot c_rot0"),
    "omega0": ("rad/s", "natural angular frequency sqrt(c_rot / I_MG0)"),
    "d_rot": ("N m s/rad", "rotational damping (damping_convention, docs/model_notes.md)"),
    "c_x_eff": ("N/m", "lateral joint stiffness of the double models"),
    "d_x_eff": ("N s/m", "lateral joint damping of the double models"),
}


def register(app: typer.Typer) -> None:
    """Add the ``params`` command to ``app``."""

    @app.command("params")
    def params_cmd(
        model: ModelOpt = "single",
        preset: PresetOpt = None,
        set_: SetOpt = None,
        config: ConfigOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        json_: JsonOpt = False,
        wide: WideOpt = False,
        template: Annotated[bool, typer.Option(
            "--template", help="Print a commented TOML file of every field (unit, range, "
            "meaning; the values after overrides) to edit and pass back with --config.")
        ] = False,
    ) -> None:
        """Show the parameters (after overrides) with units, ranges and derived values."""
        p = resolve_params(preset, set_, config, speed_kmh, mu_level, model)
        preset = preset or default_preset_name(model)
        if template:
            from mtbctl.params_template import params_template

            sys.stdout.write(params_template(p, preset))
            return
        data = {"preset": preset, "params": p.to_dict(), "derived": p.derived_dict()}

        def show(d):
            rows = []
            for name, value in d["params"].items():
                if name in FIELD_SPECS:
                    spec = FIELD_SPECS[name]
                    rows.append({"name": name, "value": value, "unit": spec.unit,
                                 "range": spec.range_text(), "meaning": spec.doc})
                elif name in CHOICE_FIELDS:
                    rows.append({"name": name, "value": str(value), "unit": "",
                                 "range": " | ".join(CHOICE_FIELDS[name]), "meaning": ""})
                else:
                    rows.append({"name": name, "value": str(value), "unit": "",
                                 "range": "path", "meaning": TEXT_FIELDS.get(name, "")})
            for name, value in d["derived"].items():
                unit, meaning = DERIVED.get(name, ("", ""))
                rows.append({"name": name, "value": value, "unit": unit, "range": "derived",
                             "meaning": meaning})
            cols = [Col("name", "name", numeric=False),
                    Col("value", "value", fmt=lambda v: v if isinstance(v, str)
                        else "-" if v is None else f"{v:.6g}"),
                    Col("unit", "unit", numeric=False), Col("range", "range", numeric=False)]
            if wide:
                cols.append(Col("meaning", "meaning", numeric=False))
            print_table(console, cols, rows, title=f"parameters ({preset})", wide=wide)
            if not wide:
                console.print("[dim]--wide adds the meaning of every field[/]")

        emit(data, json_, show)
