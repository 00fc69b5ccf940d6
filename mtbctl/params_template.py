"""A commented TOML template of every parameter (``mtbctl params --template``).

Each field is written as ``name = value`` (the preset's value) above a comment with its
unit, allowed range and meaning; fields whose default is derived from others (``None``)
are written commented out. The file loads back unchanged with ``--config FILE``, so a
user copies it, edits the numbers of their own brake and passes it to any command.
"""

from __future__ import annotations

import math

from plant.params import CHOICE_FIELDS, FIELD_SPECS, TEXT_FIELDS, BrakeParams, field_names

__all__ = ["GROUPS", "params_template"]

GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("Mechanics of one magnet lever (thesis 3.1.1, Table 4.1)",
     ("C_rot", "c_rot0", "D", "damping_convention", "m_MG", "a", "l")),
    ("Friction (2.3), Table 2.2; linear law of chapter 4",
     ("mu_G", "k_mu", "friction_law", "mu_level", "mu_table", "v_eps", "kappa")),
    ("Magnetic circuit and coil (3.9)-(3.18)",
     ("G", "R_el", "N", "R_m0", "a_hyp", "b_hyp", "a_hyp0", "z0", "A", "mu0")),
    ("Operating point", ("u_src", "v", "F_cyl")),
    ("Double-magnet coupling (3.4)-(3.5)", ("b", "c_x", "d_x")),
)
"""Sections of the template; fields not listed go to a last section."""


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, int):
        return str(value)
    v = float(value)
    if math.isfinite(v) and v == int(v) and abs(v) < 1e15:
        return f"{v:.1f}"
    return repr(v)


def _field(name: str, value) -> list[str]:
    if name in FIELD_SPECS:
        spec = FIELD_SPECS[name]
        unit = spec.unit if spec.unit not in ("", "-") else "dimensionless"
        note = f"# {spec.doc} [{unit}], range {spec.range_text()}"
        if spec.optional:
            note += "; leave unset to derive it"
    elif name in CHOICE_FIELDS:
        note = f"# one of: {' | '.join(CHOICE_FIELDS[name])}"
    else:
        note = f"# {TEXT_FIELDS.get(name, name)}"
    line = f"{name} = {_toml_value(value)}" if value is not None else f"# {name} = "
    return [note, line]


def params_template(params: BrakeParams | None = None, preset_name: str = "thesis-ch4"
                    ) -> str:
    """The commented TOML template with the values of ``params`` (default Table 4.1)."""
    p = params or BrakeParams()
    values = p.to_dict()
    names = field_names()
    lines = [
        f"# mtbctl parameter file (values of preset {preset_name}); SI units throughout.",
        "# Edit the numbers of your brake and pass the file to any command:",
        "#   mtbctl eig --config my_brake.toml",
        "# Every field is optional: a missing one keeps the preset's value, so the file",
        "# may be cut down to the fields you change. Ranges: ( ) open, [ ] closed bound.",
        "",
    ]
    seen: set[str] = set()
    for title, group in (*GROUPS, ("Four-magnet frame, contacts and actuators",
                                   tuple(n for n in names
                                         if n not in {g for _, gs in GROUPS for g in gs}))):
        members = [n for n in group if n in values and n not in seen]
        if not members:
            continue
        lines.append(f"# --- {title} ---")
        for n in members:
            lines += _field(n, values[n])
            seen.add(n)
        lines.append("")
    return "\n".join(lines).rstrip("\n") + "\n"
