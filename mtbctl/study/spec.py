"""Declarative study files: parse, validate, hash and expand into points.

A study file (TOML) names the models, designs, controllers, scenarios, analyses and a
parameter grid; every point of the product of all of them is one task. Example::

    [study]
    name = "ch4_crot_kmu"
    preset = "thesis-ch4"
    models = ["single"]
    analyses = ["eig", "steady_state"]
    seed = 1
    chunk_size = 32

    [params]              # fixed overrides of the preset
    D = 0.025

    [grid.C_rot]          # 21 points, end points included
    range = [0.5, 2.5]
    n = 21

    [grid.k_mu]
    range = [-0.04, 0.0]
    step = 0.005

    [grid]
    speed_kmh = [5.0, 20.0]          # a plain list

    [grid.mu_G]
    random = "uniform"               # uniform | loguniform | normal
    low = 0.25
    high = 0.35
    n = 4

Axis names are :class:`~plant.params.BrakeParams` fields or the edge axes ``speed_kmh``
(sets ``v``) and ``mu_level`` (friction characteristic (2.3) as ``--mu-level``: with the
linear law mu_G and k_mu follow from the fit at the speed). Random axes draw their values
once from the study seed and the axis name. Points are numbered row-major over
models x designs x controllers x scenarios x the grid axes in file order (last fastest);
each point gets a seed derived from the study seed and its id.

Every error is a :class:`~mtbctl.study.errors.StudyError` naming the file, the line and
the key, and the valid choices.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from mtbctl.common import resolve_params
from mtbctl.study.catalogue import ANALYSES, CONTROLLERS, SCENARIOS
from mtbctl.study.toml_spec import (
    SpecContext,
    check_keys,
    parse_toml,
    read_spec_file,
    table_of,
    value_of,
)
from plant.designs import DESIGNS
from plant.errors import ModelError, ParameterError
from plant.models import MODEL_NAMES, get_model
from plant.params import CHOICE_FIELDS, field_names
from plant.presets import PRESETS

__all__ = [
    "EDGE_AXES",
    "SCHEMA_VERSION",
    "Axis",
    "PointSpec",
    "Study",
    "load_study",
    "parse_study",
]

SCHEMA_VERSION = 1
"""Version of the study-file format (part of the study hash)."""

EDGE_AXES: dict[str, str] = {
    "speed_kmh": "vehicle speed in km/h (sets v)",
    "mu_level": "friction characteristic (2.3): high, mean, low (as --mu-level)",
}
"""Axes that are not BrakeParams fields but are converted at the edge."""

_NAME_RE = re.compile(r"[A-Za-z0-9_][A-Za-z0-9._-]{0,127}")
"""Allowed study names: one folder name that cannot leave the studies folder."""

_TOP_KEYS = ("study", "params", "grid", "options", "report")
_STUDY_KEYS = ("name", "description", "seed", "preset", "models", "designs",
               "controllers", "scenarios", "analyses", "chunk_size")
_REPORT_KEYS = ("maps", "metric", "bars", "pareto", "title")
_RANDOM_KINDS: dict[str, tuple[str, ...]] = {
    "uniform": ("low", "high"), "loguniform": ("low", "high"), "normal": ("mean", "std")}
_AXIS_KEYS = ("values", "range", "n", "step", "scale", "random", "low", "high", "mean",
              "std")


@dataclass(frozen=True)
class Axis:
    """One grid axis with its expanded values.

    Attributes
    ----------
    name : str
        Parameter or edge-axis name.
    values : tuple
        Expanded values (floats, or str for choice fields).
    spec : dict
        The axis as written (normalised), part of the study hash.
    """

    name: str
    values: tuple
    spec: dict


@dataclass(frozen=True)
class PointSpec:
    """One point of a study: what to compute, as plain (picklable) data.

    Attributes
    ----------
    point_id : int
        Row-major index over the study product.
    chunk_id : int
        Chunk the point belongs to (``point_id // chunk_size``).
    model, design, controller : str
        Model, passive design and controller names.
    scenario : str or None
        Scenario name (time-domain analyses) or None.
    axes : dict
        Grid values of the point.
    params : dict
        Full parameter set (``BrakeParams.to_dict()``).
    seed : int
        Seed derived from the study seed and ``point_id``.
    """

    point_id: int
    chunk_id: int
    model: str
    design: str
    controller: str
    scenario: str | None
    axes: dict
    params: dict
    seed: int


@dataclass(frozen=True)
class Study:
    """A validated study.

    Attributes
    ----------
    name, description : str
        Name and free text.
    seed : int
        Study seed (random axes, per-point seeds).
    preset : str
        Parameter preset the points start from.
    models : tuple of str
        Models.
    designs : dict of str to tuple of str
        Designs per model.
    controllers, scenarios : tuple of str
        Controllers and scenarios (``scenarios`` may be empty).
    analyses : tuple of str
        Analyses run at every point.
    options : dict
        Options per analysis (defaults filled in).
    params : dict
        Fixed overrides of the preset.
    axes : tuple of Axis
        Grid axes in file order.
    chunk_size : int
        Points per chunk (one store transaction each).
    report : dict
        Report options (not part of the hash).
    source : str
        The file's text.
    path : str or None
        Where it was read from.
    """

    name: str
    description: str
    seed: int
    preset: str
    models: tuple[str, ...]
    designs: dict[str, tuple[str, ...]]
    controllers: tuple[str, ...]
    scenarios: tuple[str, ...]
    analyses: tuple[str, ...]
    options: dict[str, dict]
    params: dict[str, Any]
    axes: tuple[Axis, ...]
    chunk_size: int
    report: dict = field(default_factory=dict)
    source: str = ""
    path: str | None = None

    # --- identity ---------------------------------------------------------------------
    def canonical(self) -> dict[str, Any]:
        """Everything that determines the results, as JSON-able data (hash input)."""
        return {
            "schema": SCHEMA_VERSION,
            "name": self.name,
            "seed": self.seed,
            "preset": self.preset,
            "models": list(self.models),
            "designs": {m: list(d) for m, d in self.designs.items()},
            "controllers": list(self.controllers),
            "scenarios": list(self.scenarios),
            "analyses": list(self.analyses),
            "options": self.options,
            "params": self.params,
            "axes": [[a.name, a.spec, list(a.values)] for a in self.axes],
            "chunk_size": self.chunk_size,
        }

    @property
    def hash(self) -> str:
        """SHA-256 of the canonical JSON of :meth:`canonical` (hex)."""
        text = json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    # --- expansion --------------------------------------------------------------------
    def combos(self) -> list[tuple[str, str, str, str | None]]:
        """The (model, design, controller, scenario) combinations in order."""
        scen: Sequence[str | None] = self.scenarios or (None,)
        return [(m, d, c, s) for m in self.models for d in self.designs[m]
                for c in self.controllers for s in scen]

    @property
    def n_points(self) -> int:
        """Number of points."""
        return len(self.combos()) * math.prod(len(a.values) for a in self.axes)

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return -(-self.n_points // self.chunk_size)

    def points(self) -> list[PointSpec]:
        """Expand the study into its points (parameter sets validated; computed once)."""
        return list(self._points)

    @cached_property
    def _points(self) -> tuple[PointSpec, ...]:
        out = []
        grid = list(itertools.product(*(a.values for a in self.axes)))
        names = [a.name for a in self.axes]
        pid = 0
        for model, design, controller, scenario in self.combos():
            for values in grid:
                axes = dict(zip(names, values))
                out.append(PointSpec(
                    point_id=pid, chunk_id=pid // self.chunk_size, model=model,
                    design=design, controller=controller, scenario=scenario, axes=axes,
                    params=self.point_params(axes), seed=point_seed(self.seed, pid),
                ))
                pid += 1
        return tuple(out)

    def chunks(self) -> list[tuple[int, list[PointSpec]]]:
        """Points grouped into chunks, ``[(chunk_id, points), ...]``."""
        pts = self.points()
        return [(k, pts[k * self.chunk_size:(k + 1) * self.chunk_size])
                for k in range(self.n_chunks)]

    def point_params(self, axes: Mapping[str, Any]) -> dict[str, Any]:
        """Full parameter set (as a dict) of the point with grid values ``axes``."""
        changes = {**self.params, **axes}
        speed = changes.pop("speed_kmh", None)
        mu_level = changes.pop("mu_level", None)
        params = resolve_params(self.preset, None, changes, speed, mu_level)
        return params.to_dict()


def point_seed(study_seed: int, point_id: int) -> int:
    """Seed of a point: independent streams from ``SeedSequence(study_seed, (point_id,))``."""
    seq = np.random.SeedSequence(entropy=study_seed, spawn_key=(point_id,))
    return int(seq.generate_state(1, dtype=np.uint32)[0])


# --- parsing --------------------------------------------------------------------------


def load_study(path: str | Path) -> Study:
    """Read and validate the study file at ``path``.

    Raises
    ------
    StudyError
        If the file is missing, not TOML, or invalid (key, line and choices named).
    """
    return parse_study(read_spec_file(path, "study"), str(path))


def parse_study(source: str, path: str | None = None) -> Study:
    """Parse and validate study TOML text (see the module docstring for the format)."""
    ctx = SpecContext(source, path)
    data = parse_toml(source, path)
    check_keys(ctx, data, _TOP_KEYS, ())
    if "study" not in data:
        raise ctx.error("missing table [study]", "study")
    st = table_of(ctx, data, "study")
    check_keys(ctx, st, _STUDY_KEYS, ("study",))

    name = value_of(ctx, st, "name", str, None, "study")
    if not _NAME_RE.fullmatch(name) or name in (".", ".."):
        raise ctx.error(f"name {name!r} must be a plain folder name (letters, digits, '.', "
                        "'_', '-'; no '/', '..' or absolute path): it names the folder "
                        "studies/<name>", "study", "name")
    description = value_of(ctx, st, "description", str, "", "study")
    seed = value_of(ctx, st, "seed", int, 0, "study")
    chunk_size = value_of(ctx, st, "chunk_size", int, 32, "study")
    if chunk_size < 1:
        raise ctx.error(f"must be a positive integer, got {chunk_size}", "study", "chunk_size")
    preset = value_of(ctx, st, "preset", str, "thesis-ch4", "study")
    if preset not in PRESETS:
        raise ctx.error(f"preset {preset!r} is unknown", "study", "preset", choices=PRESETS)

    models = _names(ctx, st, "models", None, MODEL_NAMES)
    controllers = _names(ctx, st, "controllers", ["passive"], CONTROLLERS)
    scenarios = _names(ctx, st, "scenarios", [], SCENARIOS, allow_empty=True)
    analyses = _names(ctx, st, "analyses", None, ANALYSES)
    designs = _designs(ctx, st, models)

    options = _options(ctx, data.get("options", {}), analyses)
    for a in analyses:
        if "scenario" in ANALYSES[a].needs and not scenarios:
            raise ctx.error(f"analysis {a!r} needs at least one scenario in study.scenarios",
                            "study", "analyses", choices=SCENARIOS or ("(none registered)",))

    active = [c for c in controllers if c != "passive"]
    open_loop = [a for a in analyses if "closed_loop" not in ANALYSES[a].needs]
    if active and open_loop:
        raise ctx.error(
            f"analyses {open_loop} describe the passive brake and ignore controllers "
            f"{active}; list only closed-loop analyses (e.g. braking) with them, or put "
            "the open-loop analyses in a study of their own", "study", "analyses")

    params = _params(ctx, data.get("params", {}), preset)
    axes = _axes(ctx, data.get("grid", {}), seed)
    report = _report(ctx, data.get("report", {}))

    study = Study(name=name, description=description, seed=seed, preset=preset,
                  models=tuple(models), designs=designs, controllers=tuple(controllers),
                  scenarios=tuple(scenarios), analyses=tuple(analyses), options=options,
                  params=params, axes=tuple(axes), chunk_size=chunk_size, report=report,
                  source=source, path=path)
    _check_points(ctx, study)
    _check_models(ctx, study)
    return study








def _names(ctx: SpecContext, st: Mapping, key: str, default, valid, allow_empty=False) -> list[str]:
    if key not in st:
        if default is None:
            raise ctx.error("is required", "study", key, choices=valid)
        return list(default)
    value = st[key]
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ctx.error(f"must be a list of names, got {value!r}", "study", key, choices=valid)
    if not value and not allow_empty:
        raise ctx.error("is empty", "study", key, choices=valid)
    for v in value:
        if v not in valid:
            raise ctx.error(f"{v!r} is unknown", "study", key, choices=valid)
    if len(set(value)) != len(value):
        raise ctx.error(f"lists a name twice: {value!r}", "study", key)
    return list(value)


def _designs(ctx: SpecContext, st: Mapping, models: list[str]) -> dict[str, tuple[str, ...]]:
    raw = st.get("designs", ["original"])
    if isinstance(raw, str | list):
        table = {m: raw for m in models}
    elif isinstance(raw, Mapping):
        for m in raw:
            if m not in models:
                raise ctx.error(f"names model {m!r}, which is not in study.models",
                                "study", "designs", m, choices=models)
        table = {m: raw.get(m, ["original"]) for m in models}
    else:
        raise ctx.error("must be a list of design names or a table model -> list",
                        "study", "designs", choices=DESIGNS)
    out = {}
    for m, names in table.items():
        key = ("study", "designs", m) if isinstance(raw, Mapping) and m in raw else (
            "study", "designs")
        names = [names] if isinstance(names, str) else names
        if not isinstance(names, list) or not names:
            raise ctx.error("must be a non-empty list of design names", *key, choices=DESIGNS)
        for d in names:
            if d not in DESIGNS:
                raise ctx.error(f"design {d!r} is unknown", *key, choices=DESIGNS)
        out[m] = tuple(names)
    return out


def _options(ctx: SpecContext, raw: Any, analyses: list[str]) -> dict[str, dict]:
    if not isinstance(raw, Mapping):
        raise ctx.error("must be a table of tables [options.ANALYSIS]", "options")
    for a in raw:
        if a not in analyses:
            raise ctx.error(f"gives options for {a!r}, which is not in study.analyses",
                            "options", a, choices=analyses)
    out = {}
    for a in analyses:
        defaults = dict(ANALYSES[a].options)
        given = raw.get(a, {})
        if not isinstance(given, Mapping):
            raise ctx.error("must be a table", "options", a)
        check_keys(ctx, given, tuple(defaults) or ("(no options)",), ("options", a))
        for k, v in given.items():
            if type(v) is not type(defaults[k]) and not (
                    isinstance(defaults[k], float) and isinstance(v, int)):
                raise ctx.error(f"must be of type {type(defaults[k]).__name__}, got {v!r}",
                                "options", a, k)
            if isinstance(v, int | float) and not isinstance(v, bool):
                low = ANALYSES[a].option_lower(k)
                if not math.isfinite(v) or v < low[0] or (low[1] and v == low[0]):
                    op = ">" if low[1] else ">="
                    raise ctx.error(f"must be a finite number {op} {low[0]:g}, got {v!r}",
                                    "options", a, k)
        defaults.update(given)
        out[a] = defaults
    return out


def _valid_axis_names() -> list[str]:
    return [*field_names(), *EDGE_AXES]


def _check_value(ctx: SpecContext, name: str, value: Any, *key: str) -> Any:
    if name in CHOICE_FIELDS:
        if value not in CHOICE_FIELDS[name]:
            raise ctx.error(f"{value!r} is not allowed for {name}", *key,
                            choices=CHOICE_FIELDS[name])
        return value
    if name == "mu_level":
        from plant.friction import MU_FIT_LEVELS

        if value not in MU_FIT_LEVELS:
            raise ctx.error(f"{value!r} is not a friction level", *key, choices=MU_FIT_LEVELS)
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ctx.error(f"must be a number, got {value!r}", *key)
    if not math.isfinite(value):
        raise ctx.error(f"must be finite, got {value!r}", *key)
    return float(value)


def _params(ctx: SpecContext, raw: Any, preset: str) -> dict[str, Any]:
    if not isinstance(raw, Mapping):
        raise ctx.error("must be a table NAME = VALUE", "params")
    valid = _valid_axis_names()
    out = {}
    for k, v in raw.items():
        if k not in valid:
            raise ctx.error(f"unknown parameter {k!r}", "params", k, choices=valid)
        if v is None or (isinstance(v, str) and k not in CHOICE_FIELDS and k != "mu_level"):
            raise ctx.error(f"must be a value, got {v!r}", "params", k)
        out[k] = _check_value(ctx, k, v, "params", k)
    return out


def _axes(ctx: SpecContext, raw: Any, seed: int) -> list[Axis]:
    if not isinstance(raw, Mapping):
        raise ctx.error("must be a table of axes", "grid")
    if not raw:
        raise ctx.error("the grid is empty: give at least one axis (e.g. [grid.C_rot] "
                        "with range = [0.5, 2.5] and n = 21)", "grid")
    valid = _valid_axis_names()
    axes = []
    for name, spec in raw.items():
        key = ("grid", name)
        if name not in valid:
            raise ctx.error(f"unknown parameter {name!r}", *key, choices=valid)
        if isinstance(spec, list):
            spec = {"values": spec}
        if not isinstance(spec, Mapping):
            raise ctx.error("must be a list of values or a table (values | range with n or "
                            "step | random)", *key)
        spec = dict(spec)
        check_keys(ctx, spec, _AXIS_KEYS, key)
        values = _axis_values(ctx, name, spec, seed, key)
        if len(values) == 0:
            raise ctx.error("the axis is empty (no values)", *key)
        axes.append(Axis(name, tuple(values), spec))
    return axes


def _num(ctx: SpecContext, spec: Mapping, k: str, key: tuple, positive: bool = False) -> float:
    if k not in spec:
        raise ctx.error("is required here", *key, k)
    v = spec[k]
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ctx.error(f"must be a finite number, got {v!r}", *key, k)
    if positive and v <= 0:
        raise ctx.error(f"must be > 0, got {v!r}", *key, k)
    return float(v)


def _count(ctx: SpecContext, spec: Mapping, key: tuple) -> int:
    n = spec.get("n")
    if isinstance(n, bool) or not isinstance(n, int):
        raise ctx.error(f"must be an integer number of points, got {n!r}", *key, "n")
    if n < 1:
        raise ctx.error(f"must be >= 1, got {n} (an empty axis)", *key, "n")
    return n


def _axis_values(ctx: SpecContext, name: str, spec: dict, seed: int, key: tuple) -> list:
    kinds = [k for k in ("values", "range", "random") if k in spec]
    if len(kinds) != 1:
        raise ctx.error("give exactly one of values, range or random", *key,
                        choices=("values", "range", "random"))
    kind = kinds[0]
    rk = spec.get("random")
    random_keys = _RANDOM_KINDS.get(rk, ()) if isinstance(rk, str) else ()
    allowed = {"values": {"values"}, "range": {"range", "n", "step", "scale"},
               "random": {"random", "n", *random_keys}}[kind]
    for k in spec:
        if k not in allowed:
            raise ctx.error(f"key {k!r} does not go with {kind!r}", *key, k,
                            choices=sorted(allowed))
    if kind == "values":
        vals = spec["values"]
        if not isinstance(vals, list):
            raise ctx.error(f"must be a list, got {vals!r}", *key, "values")
        return [_check_value(ctx, name, v, *key, "values") for v in vals]
    if name in CHOICE_FIELDS or name == "mu_level":
        raise ctx.error(f"{name} takes names, use values = [...]", *key, kind)
    if kind == "range":
        rng = spec["range"]
        if (not isinstance(rng, list) or len(rng) != 2
                or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in rng)):
            raise ctx.error(f"must be [start, stop], got {rng!r}", *key, "range")
        lo, hi = float(rng[0]), float(rng[1])
        if ("n" in spec) == ("step" in spec):
            raise ctx.error("give exactly one of n or step with range", *key, "range",
                            choices=("n", "step"))
        scale = spec.get("scale", "linear")
        if scale not in ("linear", "log"):
            raise ctx.error(f"{scale!r} is unknown", *key, "scale", choices=("linear", "log"))
        if scale == "log" and (lo <= 0 or hi <= 0):
            raise ctx.error("a log range needs positive end points", *key, "range")
        if "n" in spec:
            n = _count(ctx, spec, key)
            if scale == "log":
                return [float(v) for v in np.geomspace(lo, hi, n)]
            return [float(v) for v in np.linspace(lo, hi, n)]
        if scale == "log":
            raise ctx.error("a log range takes n, not step", *key, "step")
        step = _num(ctx, spec, "step", key, positive=True)
        if hi < lo:
            raise ctx.error(f"stop {hi} < start {lo} with a positive step", *key, "range")
        n = math.floor((hi - lo) / step + 1e-9) + 1
        return [float(lo + k * step) for k in range(n)]
    dist = spec["random"]
    if dist not in _RANDOM_KINDS:
        raise ctx.error(f"distribution {dist!r} is unknown", *key, "random",
                        choices=_RANDOM_KINDS)
    n = _count(ctx, spec, key)
    a_name, b_name = _RANDOM_KINDS[dist]
    a = _num(ctx, spec, a_name, key)
    b = _num(ctx, spec, b_name, key, positive=(dist == "normal"))
    gen = np.random.default_rng(np.random.SeedSequence(
        entropy=seed, spawn_key=(zlib.crc32(name.encode()),)))
    if dist == "uniform":
        if b <= a:
            raise ctx.error(f"high {b} must exceed low {a}", *key, "high")
        vals = gen.uniform(a, b, n)
    elif dist == "loguniform":
        if a <= 0 or b <= a:
            raise ctx.error(f"needs 0 < low < high, got low {a}, high {b}", *key, "low")
        vals = np.exp(gen.uniform(math.log(a), math.log(b), n))
    else:
        vals = gen.normal(a, b, n)
    return [float(v) for v in vals]


def _report(ctx: SpecContext, raw: Any) -> dict:
    if not isinstance(raw, Mapping):
        raise ctx.error("must be a table", "report")
    check_keys(ctx, raw, _REPORT_KEYS, ("report",))
    out = dict(raw)
    for m in out.get("maps", []):
        if not (isinstance(m, list) and len(m) in (2, 3) and all(isinstance(s, str) for s in m)):
            raise ctx.error(f"each map is [x_axis, y_axis] or [x, y, column], got {m!r}",
                            "report", "maps")
    pareto = out.get("pareto")
    if pareto is not None and not (isinstance(pareto, list) and len(pareto) == 2):
        raise ctx.error(f"must be [x_column, y_column], got {pareto!r}", "report", "pareto")
    return out


def _check_models(ctx: SpecContext, study: Study) -> None:
    base = study.point_params({a.name: a.values[0] for a in study.axes})
    from plant.params import BrakeParams

    params = BrakeParams(**base)
    for m in study.models:
        for d in study.designs[m]:
            try:
                model = get_model(m, params, d)
            except ModelError as exc:
                key = ("study", "designs", m) if ("study", "designs", m) in ctx.lines else (
                    "study", "designs")
                raise ctx.error(f"model {m!r} cannot be built with design {d!r}: {exc}",
                                *key, choices=("original",)) from None
            for a in study.analyses:
                check = ANALYSES[a].check
                problem = check(model, study.options[a]) if check else None
                if problem:
                    raise ctx.error(problem, "options", a)


def _check_points(ctx: SpecContext, study: Study) -> None:
    try:
        study.points()              # expands and validates every parameter set once
        return
    except ParameterError:
        pass
    names = [a.name for a in study.axes]
    for values in itertools.product(*(a.values for a in study.axes)):
        axes = dict(zip(names, values))
        try:
            study.point_params(axes)
        except ParameterError as exc:
            culprit = next((n for n in names if repr(n) in str(exc) or
                            (n == "speed_kmh" and "'v'" in str(exc))), None)
            key = ("grid", culprit) if culprit else ("params",)
            raise ctx.error(f"point {axes} is invalid: {exc}", *key) from None
    raise ctx.error("a point has an invalid parameter set", "params")
