"""Parameter set of the magnet models, with units, validation and derived values.

One frozen dataclass, :class:`BrakeParams`, holds every number the single, double and
N-magnet lever models need. Field names follow the thesis symbols (Table 4.1, 5.1, 5.3).
Derived values (inertia, rotational stiffness and damping, default lateral stiffness of
the double model) are properties computed by the functions in :mod:`plant.derived`, the
same functions the symbolic models use, so a derived value can never go stale.

Overrides come as ``NAME=VALUE`` strings (``--set`` on the command line) or a TOML
table; unknown names and out-of-range values raise :class:`~plant.errors.ParameterError`
naming the field, the value and the allowed range.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from plant import derived
from plant.errors import InputFileError, ParameterError

__all__ = [
    "CHOICE_FIELDS",
    "CORE_FIELDS",
    "FIELD_SPECS",
    "FRAME_FIELDS",
    "TEXT_FIELDS",
    "BrakeParams",
    "FieldSpec",
    "check_field_value",
    "parse_overrides",
]


@dataclass(frozen=True)
class FieldSpec:
    """Unit, meaning and allowed range of one numeric parameter.

    Attributes
    ----------
    unit : str
        SI unit of the field.
    doc : str
        One-line meaning, with the thesis symbol.
    lower : float
        Lower bound (``-inf`` for none).
    lower_open : bool
        True if the lower bound itself is not allowed (strictly positive fields).
    upper : float
        Upper bound (``inf`` for none).
    optional : bool
        True if ``None`` is allowed (the value is then derived from other fields).
    """

    unit: str
    doc: str
    lower: float = -math.inf
    lower_open: bool = False
    upper: float = math.inf
    optional: bool = False

    def range_text(self) -> str:
        """Return the allowed range as text, e.g. ``(0, inf)`` or ``[0, 1]``."""
        lo = "(" if self.lower_open or self.lower == -math.inf else "["
        hi = ")" if self.upper == math.inf else "]"
        return f"{lo}{self.lower:g}, {self.upper:g}{hi}"


_POS: dict[str, Any] = {"lower": 0.0, "lower_open": True}
_NONNEG: dict[str, Any] = {"lower": 0.0}

FIELD_SPECS: dict[str, FieldSpec] = {
    "C_rot": FieldSpec("-", "relative rotational stiffness C_rot = c_rot / c_rot0", **_POS),
    "c_rot0": FieldSpec("N m/rad", "reference rotational stiffness c_rot,0", **_POS),
    "D": FieldSpec("-", "damping ratio D of the mechanical subsystem (3.2)", **_NONNEG),
    "m_MG": FieldSpec("kg", "point mass m_MG of one magnet lever (I_MG,0 = m_MG a^2)", **_POS),
    "a": FieldSpec("m", "lateral distance a of the friction line from the joint", **_POS),
    "l": FieldSpec("m", "longitudinal distance l of the contact point from the joint", **_POS),
    "mu_G": FieldSpec("-", "constant part of the friction coefficient (linear law)", **_NONNEG),
    "k_mu": FieldSpec("s/m", "friction slope dmu/dv_rel (linear law)"),
    "G": FieldSpec("1/Ohm", "eddy-current loss factor G (3.9)", **_POS),
    "R_el": FieldSpec("Ohm", "electric resistance R_el of one coil's share of a loop", **_POS),
    "N": FieldSpec("-", "number of windings N of one coil", **_POS),
    "R_m0": FieldSpec("A/(V s)", "constant (iron) magnetic reluctance R_m,fe = R_m,0", **_POS),
    "a_hyp": FieldSpec("m", "coefficient a_hyp of the air-gap model (3.11)", **_POS),
    "b_hyp": FieldSpec("m", "coefficient b_hyp of the air-gap model (3.11)", **_POS),
    "a_hyp0": FieldSpec("m", "offset a_hyp,0 = a_0 of the air-gap model (3.11)"),
    "z0": FieldSpec("m", "vertical offset z_0 of the magnet resting on the rail (3.11)"),
    "A": FieldSpec("m^2", "magnetic cross-section A of the air gap", **_POS),
    "mu0": FieldSpec("N/A^2", "vacuum permeability mu_0", **_POS),
    "u_src": FieldSpec("V", "source voltage u_src (nominal input)", **_NONNEG),
    "v": FieldSpec("m/s", "vehicle (sliding) speed v~", **_NONNEG),
    "b": FieldSpec("m", "lateral lever extension b of the double model (Fig. 3.5)", **_POS),
    "c_x": FieldSpec(
        "N/m", "lateral coupling stiffness c_x (default c_rot/(2 b^2))", optional=True, **_POS
    ),
    "d_x": FieldSpec(
        "N s/m", "lateral coupling damping d_x (default d_rot/(2 b^2))", optional=True, **_NONNEG
    ),
    "v_eps": FieldSpec("m/s", "regularisation speed of |v| near standstill (0 = exact)", **_NONNEG),
    "kappa": FieldSpec(
        "-", "effective share of the normal force carrying lateral friction", 0.0, False, 1.0
    ),
    "F_cyl": FieldSpec("N", "actuation-cylinder force per magnet, adds to F_N (1.1)", **_NONNEG),
}

#: Numeric fields of the chapter-3/4 lever models (their order in the parameter vector).
CORE_FIELDS: tuple[str, ...] = tuple(FIELD_SPECS)

_FRAME_SPECS: dict[str, FieldSpec] = {
    "e_z": FieldSpec("m", "vertical offset e_z of the pick-up welding at jZG (Table 5.1)",
                     0.0, False, 0.01),
    "k_contact": FieldSpec("N/m", "stiffness of a magnet-rail contact (frame model)", **_POS),
    "c_contact": FieldSpec("s/m", "Hunt-Crossley damping factor of a magnet-rail contact",
                           **_NONNEG),
    "k_weld": FieldSpec("N/m", "stiffness of the pick-up-welding contact jZG (frame model)",
                        **_POS),
    "w_contact": FieldSpec("m", "smoothing width of the unilateral contacts and stops", **_POS),
    "k_stop": FieldSpec("N/m", "longitudinal stiffness of a mechanical stop (frame model)",
                        **_POS),
    "c_stop": FieldSpec("s/m", "Hunt-Crossley damping factor of a mechanical stop", **_NONNEG),
    "k_stop_y": FieldSpec("N/m", "lateral stiffness of a stop beyond its clearance", **_NONNEG),
    "c_stop_y": FieldSpec("m", "lateral clearance of the stops (each side)", **_NONNEG),
    "g": FieldSpec("m/s^2", "gravitational acceleration (frame weight)", **_NONNEG),
    "m_veh": FieldSpec("kg", "vehicle mass per brake for the vehicle-mass DoF", **_POS),
}

#: Numeric fields of the four-magnet frame model (appended after ``mu_k_level`` in the
#: parameter vector, so the lever models' indices are unchanged).
FRAME_FIELDS: tuple[str, ...] = tuple(_FRAME_SPECS)
FIELD_SPECS.update(_FRAME_SPECS)
"""Every numeric field with its unit, meaning and range."""

CHOICE_FIELDS: dict[str, tuple[str, ...]] = {
    "damping_convention": ("printed", "textbook"),
    "friction_law": ("linear", "fit", "table"),
    "mu_level": ("high", "mean", "low"),
}
"""Every text field with its allowed values."""

TEXT_FIELDS: dict[str, str] = {
    "mu_table": "CSV file of the tabulated friction law (columns v_kmh, mu); used when "
                "friction_law = table",
}
"""Free text fields (file paths) with their meaning."""


@dataclass(frozen=True)
class BrakeParams:
    """Parameters of the single, double and N-magnet lever models (SI units).

    The defaults are the thesis' Table 4.1 read as fixed in ``docs/model_notes.md`` (preset
    ``thesis-ch4``).

    Attributes
    ----------
    C_rot : float
        Relative rotational stiffness C_rot = c_rot / c_rot,0 (-). Table 4.1: 1.
    c_rot0 : float
        Reference rotational stiffness c_rot,0 (N m/rad). Table 4.1: 50 000.
    D : float
        Damping ratio D (-). Table 4.1: 0.025.
    damping_convention : {"printed", "textbook"}
        ``printed``: d_rot = 2 omega_0 D exactly as (3.2)/(4.19) print it (dimensionally
        odd, but the only reading that gives the thesis' instability at C_rot = 1);
        ``textbook``: d_rot = 2 I omega_0 D.
    m_MG : float
        Point mass of one magnet lever (kg); I_MG,0 = m_MG a^2 = 2.25 kg m^2 for 100 kg.
    a : float
        Lateral distance between friction line and joint (m). Table 4.1: 0.15.
    l : float
        Longitudinal distance of the contact point (m). Table 4.1: 0.33667.
    mu_G : float
        Constant part of the friction coefficient mu~_G for the linear law (-). 0.3.
    k_mu : float
        Friction slope k_mu = dmu/dv_rel for the linear law (s/m). Table 4.1: -0.02.
    G : float
        Eddy-current loss factor (1/Ohm). Table 4.1: 3000.
    R_el : float
        Resistance of one coil's share of its loop (Ohm). Table 4.1: 10.
    N : float
        Windings per coil (-). Table 4.1: 300.
    R_m0 : float
        Iron reluctance R_m,fe = R_m,0 (A/(V s)). Table 4.1: 455 000.
    a_hyp, b_hyp, a_hyp0 : float
        Air-gap model (3.11) coefficients (m): 0.0021, 0.01, -0.002.
    z0 : float
        Vertical offset z_0 (m); not in Table 4.1, 0 there (s(0) = 0.1 mm).
    A : float
        Magnetic cross-section (m^2). Table 4.1: 0.003.
    mu0 : float
        Vacuum permeability (N/A^2). Table 4.1: 1.2566e-6.
    u_src : float
        Nominal source voltage (V). Table 4.1: 100.
    v : float
        Vehicle speed v~ (m/s). Table 4.1: 2.
    b : float
        Lateral lever extension of the double model (m). Not in the thesis; with the
        default c_x, d_x it does not change any result.
    c_x, d_x : float or None
        Lateral coupling stiffness (N/m) and damping (N s/m) of the double model; ``None``
        means c_rot/(2 b^2) and d_rot/(2 b^2) (docs/model_notes.md: then the parallel double model
        is two copies of the single one).
    friction_law : {"linear", "fit", "table"}
        ``linear``: mu = mu_G + k_mu (|v_slide| - v) (Section 3.1.1); ``fit``: the
        velocity-dependent fit (2.3) with Table 2.2 at level ``mu_level``; ``table``: the
        tabulated mu(v) of the CSV file ``mu_table`` (plant/friction_table.py).
    mu_table : str or None
        CSV file (columns ``v_kmh``, ``mu``) of the ``table`` friction law.
    mu_level : {"high", "mean", "low"}
        Level of the fit (2.3) (Table 2.2), used when ``friction_law == "fit"``.
    v_eps : float
        Regularisation speed (m/s) of |v| = sqrt(v_x^2 + v_y^2 + v_eps^2) near standstill;
        0 keeps the thesis' exact form (valid while v >> l d(alpha)/dt).
    kappa : float
        Share of the normal force that carries lateral friction at the lever tip (-);
        0 reproduces chapter 4 (lateral friction neglected, v >> l d(alpha)/dt).
    F_cyl : float
        Actuation-cylinder force per magnet (N), added to the magnetic attraction in the
        normal force (1.1). 0 in chapter 4.
    e_z : float
        Vertical offset of the pick-up welding at jZG (m); Table 5.1: 0-1 mm. Four-magnet
        frame model only (:mod:`plant.frame.model`), like the fields below; the lever
        models ignore them.
    k_contact : float
        Stiffness of a magnet-rail contact (N/m).
    c_contact : float
        Hunt-Crossley damping factor of a magnet-rail contact (s/m).
    k_weld : float
        Stiffness of the pick-up-welding contact jZG (N/m).
    w_contact : float
        Smoothing width of the unilateral contacts and stops (m).
    k_stop : float
        Longitudinal stiffness of a mechanical stop (N/m).
    c_stop : float
        Hunt-Crossley damping factor of a mechanical stop (s/m).
    k_stop_y : float
        Lateral stiffness of a stop beyond its lateral clearance (N/m).
    c_stop_y : float
        Lateral clearance of the stops, each side (m).
    g : float
        Gravitational acceleration (m/s^2), for the frame weight.
    m_veh : float
        Vehicle mass per brake (kg) of the optional vehicle DoF.
    """

    C_rot: float = 1.0
    c_rot0: float = 50_000.0
    D: float = 0.025
    damping_convention: str = "printed"
    m_MG: float = 100.0
    a: float = 0.15
    l: float = 0.33667
    mu_G: float = 0.3
    k_mu: float = -0.02
    G: float = 3000.0
    R_el: float = 10.0
    N: float = 300.0
    R_m0: float = 455_000.0
    a_hyp: float = 0.0021
    b_hyp: float = 0.01
    a_hyp0: float = -0.002
    z0: float = 0.0
    A: float = 0.003
    mu0: float = 1.2566e-6
    u_src: float = 100.0
    v: float = 2.0
    b: float = 0.5
    c_x: float | None = None
    d_x: float | None = None
    friction_law: str = "linear"
    mu_level: str = "mean"
    mu_table: str | None = None
    v_eps: float = 0.0
    kappa: float = 0.0
    F_cyl: float = 0.0
    e_z: float = 0.0
    k_contact: float = 2.0e8
    c_contact: float = 0.5
    k_weld: float = 2.0e8
    w_contact: float = 2.0e-6
    k_stop: float = 5.0e7
    c_stop: float = 0.5
    k_stop_y: float = 5.0e7
    c_stop_y: float = 0.005
    g: float = 9.81
    m_veh: float = 15_000.0

    def __post_init__(self) -> None:
        for name, spec in FIELD_SPECS.items():
            _check_number(name, getattr(self, name), spec)
        for name, choices in CHOICE_FIELDS.items():
            value = getattr(self, name)
            if value not in choices:
                raise ParameterError(
                    f"parameter {name!r} = {value!r} is not allowed; expected one of "
                    f"{', '.join(choices)}"
                )
        if self.mu_table is not None and not isinstance(self.mu_table, str):
            raise ParameterError(f"parameter 'mu_table' = {self.mu_table!r}: expected the "
                                 "path of a CSV file (v_kmh, mu)")
        if self.friction_law == "table":
            if self.mu_table is None:
                raise ParameterError("friction_law = 'table' needs mu_table = PATH (a CSV "
                                     "file with columns v_kmh, mu)")
            self.friction_table()  # read and check it now: errors name the file

    def friction_table(self):
        """The tabulated mu(v) of ``mu_table`` (:class:`plant.friction_table.MuTable`),
        or None when the law is not ``table``."""
        if self.friction_law != "table":
            return None
        from plant.friction_table import load_mu_table

        return load_mu_table(self.mu_table)

    # --- derived values -------------------------------------------------------------
    @property
    def I_MG0(self) -> float:
        """Moment of inertia I_MG,0 = m_MG a^2 of one lever (kg m^2)."""
        return derived.inertia(self.m_MG, self.a)

    @property
    def c_rot(self) -> float:
        """Rotational stiffness c_rot = C_rot c_rot,0 (N m/rad)."""
        return derived.rotational_stiffness(self.C_rot, self.c_rot0)

    @property
    def omega0(self) -> float:
        """Undamped natural frequency omega_0 = sqrt(c_rot / I_MG,0) (rad/s), (3.1)."""
        return derived.natural_frequency(self.c_rot, self.I_MG0)

    @property
    def d_rot(self) -> float:
        """Rotational damping d_rot (N m s/rad) from D by ``damping_convention``."""
        return derived.rotational_damping(self.D, self.c_rot, self.I_MG0, self.damping_convention)

    @property
    def c_x_eff(self) -> float:
        """Lateral coupling stiffness in use (N/m): ``c_x`` or c_rot/(2 b^2)."""
        return derived.lateral_stiffness(self.c_x, self.c_rot, self.b)

    @property
    def d_x_eff(self) -> float:
        """Lateral coupling damping in use (N s/m): ``d_x`` or d_rot/(2 b^2)."""
        return derived.lateral_stiffness(self.d_x, self.d_rot, self.b)

    # --- conversion -----------------------------------------------------------------
    def replace(self, **changes: Any) -> BrakeParams:
        """Return a copy with ``changes`` applied (validated; unknown names rejected)."""
        unknown = sorted(set(changes) - set(field_names()))
        if unknown:
            raise ParameterError(_unknown_text(unknown))
        return dataclasses.replace(self, **changes)

    def with_overrides(
        self, sets: Iterable[str] | Mapping[str, Any] = (),
        config: str | Path | Mapping[str, Any] | None = None
    ) -> BrakeParams:
        """Apply a TOML config (file or mapping) and then ``NAME=VALUE`` overrides.

        Parameters
        ----------
        sets : iterable of str, or mapping
            Overrides like ``"C_rot=1.5"`` (later ones win), or a mapping
            ``{"C_rot": 1.5}``; both are validated like every other field.
        config : path or mapping, optional
            A TOML file (top-level keys, or a ``[params]`` table) or an equivalent mapping.
        """
        changes: dict[str, Any] = {}
        if config is not None:
            changes.update(_read_config(config))
        if isinstance(sets, Mapping):
            unknown = sorted(set(sets) - set(field_names()))
            if unknown:
                raise ParameterError(_unknown_text(unknown))
            changes.update(sets)
        else:
            changes.update(parse_overrides(sets))
        return self.replace(**changes)

    def to_dict(self) -> dict[str, Any]:
        """Return the fields (without derived values) as a plain dict."""
        return {name: getattr(self, name) for name in field_names()}

    def derived_dict(self) -> dict[str, float]:
        """Return the derived values as a plain dict (SI units)."""
        return {
            "I_MG0": self.I_MG0,
            "c_rot": self.c_rot,
            "omega0": self.omega0,
            "d_rot": self.d_rot,
            "c_x_eff": self.c_x_eff,
            "d_x_eff": self.d_x_eff,
        }


def field_names() -> list[str]:
    """Return the names a user may set, in declaration order."""
    return [f.name for f in dataclasses.fields(BrakeParams)]


def _unknown_text(unknown: list[str]) -> str:
    return (
        f"unknown parameter name(s) {', '.join(map(repr, unknown))}; valid names are: "
        + ", ".join(field_names())
    )


def check_field_value(name: str, value: Any) -> None:
    """Raise :class:`ParameterError` unless ``value`` is allowed for the numeric field
    ``name`` (:data:`FIELD_SPECS`: finite, inside its range)."""
    _check_number(name, value, FIELD_SPECS[name])


def _check_number(name: str, value: Any, spec: FieldSpec) -> None:
    if value is None:
        if spec.optional:
            return
        raise ParameterError(f"parameter {name!r} must be a number ({spec.unit}), got None")
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterError(
            f"parameter {name!r} must be a number ({spec.unit}), got {value!r}"
        )
    v = float(value)
    bad = (
        not math.isfinite(v)
        or v < spec.lower
        or (spec.lower_open and v == spec.lower)
        or v > spec.upper
    )
    if bad:
        raise ParameterError(
            f"parameter {name!r} = {value!r} {spec.unit} is outside its allowed range "
            f"{spec.range_text()} ({spec.doc})"
        )


def _coerce(name: str, text: str) -> Any:
    if name in CHOICE_FIELDS or name in TEXT_FIELDS:
        return None if name in TEXT_FIELDS and text.strip().lower() == "none" else text
    if text.strip().lower() in ("none", "default") and FIELD_SPECS[name].optional:
        return None
    try:
        return float(text)
    except ValueError:
        raise ParameterError(
            f"parameter {name!r}: cannot read {text!r} as a number ({FIELD_SPECS[name].unit})"
        ) from None


def parse_overrides(sets: Iterable[str]) -> dict[str, Any]:
    """Parse ``NAME=VALUE`` strings into a dict of typed values.

    Raises
    ------
    ParameterError
        For a string without ``=``, an unknown name or a value that is not a number.
    """
    out: dict[str, Any] = {}
    names = set(field_names())
    for item in sets:
        if "=" not in item:
            raise ParameterError(f"override {item!r} is not of the form NAME=VALUE")
        name, text = (s.strip() for s in item.split("=", 1))
        if name not in names:
            raise ParameterError(_unknown_text([name]))
        out[name] = _coerce(name, text)
    return out


def _read_config(config: str | Path | Mapping[str, Any]) -> dict[str, Any]:
    if isinstance(config, Mapping):
        data = dict(config)
    else:
        path = Path(config)
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise InputFileError(path, "config file does not exist", "--config") from None
        except IsADirectoryError:
            raise InputFileError(path, "is a folder; expected a TOML file", "--config") from None
        except OSError as exc:
            raise InputFileError(path, f"cannot be read ({exc.strerror})", "--config") from None
        except UnicodeDecodeError:
            raise InputFileError(path, "is not a text (TOML) file", "--config") from None
        except tomllib.TOMLDecodeError as exc:
            raise InputFileError(path, f"is not valid TOML: {exc}", "--config") from None
    if "params" in data and isinstance(data["params"], Mapping):
        data = dict(data["params"])
    names = set(field_names())
    unknown = sorted(set(data) - names)
    if unknown:
        raise ParameterError(_unknown_text(unknown))
    out: dict[str, Any] = {}
    for name, value in data.items():
        out[name] = _coerce(name, value) if isinstance(value, str) else value
    return out
