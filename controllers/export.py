"""Gain export and import: JSON (full metadata), MATLAB .mat and a C header.

JSON layout (``format: "mtbctl-controller"``, ``format_version: 1``):

- ``name``, ``kind`` (state_feedback, lqg, scheduled, output_feedback, none);
- ``software``: versions of mtbctl, python-control, numpy, scipy, casadi;
- ``plant``: model, base model, actuation, preset, overrides, passive design;
- ``design``: type, continuous/discrete, weights (Q, R, Bryson scales), closed-loop
  eigenvalues (``[{"re", "im"}]``), margins, residuals, noise covariances ...;
- ``operating_point`` (fixed gains) or ``schedule`` (v grid, km/h);
- ``state_names``, ``input_names``, ``measurements`` and ``units`` (SI per name);
- ``sample_time`` (s or null), ``continuous`` (bool);
- ``controller``: the exact numbers the controller runs on (gains, operating point,
  Kalman matrices); :func:`load_json` rebuilds an identical controller from it
  (Python floats round-trip exactly through JSON).

MATLAB: every numeric array of ``controller`` as a variable, names as cell arrays, the
full JSON text as ``metadata_json``. C header: static const arrays (printed with 17
significant digits, so the doubles are exact) and static functions

.. code-block:: c

    void mtbctl_<name>_reset(mtbctl_<name>_state *s);
    void mtbctl_<name>_update(mtbctl_<name>_state *s, const double *y, double *u);

``y``: the measurements in ``MTBCTL_<NAME>_MEASUREMENTS`` order (SI), ``u``: all plant
inputs (SI, ``MTBCTL_<NAME>_INPUTS`` order), called once per sample. The LQG update
uses the steady-state filter gain M (the Python filter, filterpy with the steady-state
covariance, agrees with it to round-off). The command is not clipped (the converter and
valve limit it, plant/actuators.py).

All writes are atomic (plant/atomic_io.py: temporary file, then rename) and refuse to
overwrite an existing file unless ``force``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from controllers.baselines import CurrentFeedback, NominalInput
from controllers.errors import DesignError
from controllers.lqr import StateFeedback
from controllers.observer import LQGController
from controllers.scheduling import ScheduledController
from plant.atomic_io import atomic_target, dumps_json, to_jsonable
from plant.errors import MtbError

__all__ = [
    "EXPORT_FORMATS",
    "controller_from_dict",
    "export_c",
    "export_controller",
    "export_dict",
    "export_json",
    "export_mat",
    "load_json",
]

EXPORT_FORMATS = ("json", "mat", "c")
"""Formats of :func:`export_controller`."""

_KINDS = {
    "state_feedback": StateFeedback,
    "lqg": LQGController,
    "scheduled": ScheduledController,
    "output_feedback": CurrentFeedback,
    "none": NominalInput,
}


def _atomic(path: Path, force: bool):
    """Atomic write context that refuses an existing file unless ``force``."""
    return atomic_target(path, overwrite=force)


def _jsonable(obj: Any) -> Any:
    """The project's JSON conversion (:func:`plant.atomic_io.to_jsonable`) after dropping
    the raw ``result`` objects of a design record."""
    return to_jsonable(_drop_results(obj))


def _drop_results(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {k: _drop_results(v) for k, v in obj.items() if k != "result"}
    if isinstance(obj, list):
        return [_drop_results(v) for v in obj]
    return obj


def _versions() -> dict[str, str]:
    out = {}
    for pkg in ("mtbctl", "control", "numpy", "scipy", "casadi", "filterpy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "unknown"
    return out


def _inner(ctrl):
    return getattr(ctrl, "controller", ctrl) if not hasattr(ctrl, "to_dict") else ctrl


def export_dict(ctrl, units: Mapping[str, str] | None = None) -> dict[str, Any]:
    """The JSON document of ``ctrl`` (see the module docstring)."""
    ctrl = _inner(ctrl)
    if not hasattr(ctrl, "to_dict"):
        raise DesignError(f"controller {type(ctrl).__name__} cannot be exported")
    d = ctrl.to_dict()
    design = dict(getattr(ctrl, "design_info", {}))
    state_names = d.get("state_names") or (
        d["measurements"] if d["kind"] == "state_feedback" else
        list(design.get("operating_point", {}).get("x", {}).keys())
    )
    doc = {
        "format": "mtbctl-controller",
        "format_version": 1,
        "name": d["name"],
        "kind": d["kind"],
        "software": _versions(),
        "plant": _jsonable(design.get("plant", {})),
        "design": _jsonable({k: v for k, v in design.items()
                             if k not in ("plant", "operating_point")}),
        "state_names": list(state_names),
        "input_names": list(d["input_names"]),
        "measurements": list(getattr(ctrl, "measurements", ())),
        "units": dict(units or design.get("units", {})),
        "sample_time": d["sample_time"],
        "continuous": d["sample_time"] is None,
        "controller": _jsonable(d),
    }
    if d["kind"] == "scheduled":
        doc["schedule"] = {"variable": "v_vcl", "v_grid_kmh": [v * 3.6 for v in d["v_grid"]],
                           "mu_level": design.get("mu_level")}
    else:
        doc["operating_point"] = _jsonable(design.get("operating_point", {}))
    return doc


def controller_from_dict(doc: Mapping[str, Any]):
    """Rebuild a controller from an export document (or its ``controller`` part)."""
    d = doc.get("controller", doc)
    kind = d.get("kind")
    if kind not in _KINDS:
        raise DesignError(f"controller kind {kind!r} is unknown; expected one of "
                          f"{', '.join(_KINDS)}")
    return _KINDS[kind].from_dict(d, doc.get("design"))


def _check_path(path: Path, suffix: str) -> Path:
    path = Path(path)
    if path.suffix.lower() != suffix:
        raise DesignError(f"export file {str(path)!r} must end in {suffix}")
    return path


def export_json(ctrl, path: str | Path, force: bool = False,
                units: Mapping[str, str] | None = None) -> Path:
    """Write ``ctrl`` as JSON atomically; refuse to overwrite unless ``force``."""
    path = _check_path(path, ".json")
    text = dumps_json(export_dict(ctrl, units)) + "\n"
    with _atomic(path, force) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return path


def load_json(path: str | Path):
    """Load a JSON export back into an identical controller (``design`` restored)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DesignError(f"controller file {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise DesignError(f"controller file {str(path)!r} is a folder") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise DesignError(f"controller file {str(path)!r} is not valid JSON: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != "mtbctl-controller":
        raise DesignError(f"{str(path)!r} is not an mtbctl controller export (expected a "
                          "JSON object with format = 'mtbctl-controller')")
    try:
        return controller_from_dict(doc)
    except MtbError:
        raise
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise DesignError(f"controller file {str(path)!r} has a wrong shape: "
                          f"{type(exc).__name__}: {exc}") from None


def _mat_vars(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_mat_vars(v, f"{key}_"))
        elif isinstance(v, list | tuple) and v and all(isinstance(s, str) for s in v):
            out[key] = np.array(v, dtype=object)
        elif isinstance(v, list | tuple):
            arr = np.array([complex(e["re"], e["im"]) if isinstance(e, dict) else e
                            for e in v]) if v and isinstance(v[0], dict) else np.asarray(v)
            out[key] = arr if arr.size else np.zeros((0,))
        elif v is None:
            out[key] = np.zeros((0,))
        else:
            out[key] = v
    return out


def export_mat(ctrl, path: str | Path, force: bool = False) -> Path:
    """Write ``ctrl`` as a MATLAB .mat file (scipy.io.savemat) atomically."""
    from scipy.io import savemat

    path = _check_path(path, ".mat")
    doc = export_dict(ctrl)
    variables = _mat_vars(doc["controller"])
    variables["metadata_json"] = json.dumps(doc)
    variables["continuous"] = bool(doc["continuous"])
    with _atomic(path, force) as tmp:
        savemat(str(tmp), variables, appendmat=False, do_compression=True)
    return path


def _c_ident(name: str) -> str:
    s = re.sub(r"[^0-9a-zA-Z_]", "_", name).lower()
    return s if s and not s[0].isdigit() else f"c_{s}"


def _c_array(name: str, a, ctype: str = "static const double") -> str:
    a = np.asarray(a, dtype=float)
    dims = "".join(f"[{max(n, 1)}]" for n in a.shape) or "[1]"

    def fmt(x):
        if x.ndim == 0:
            return f"{float(x):.17g}"
        if x.size == 0:
            return "0.0"
        return "{" + ", ".join(fmt(v) for v in x) + "}"

    body = fmt(a) if a.ndim else "{" + fmt(a) + "}"
    return f"{ctype} {name}{dims} = {body};\n"


def export_c(ctrl, path: str | Path, force: bool = False, name: str | None = None) -> Path:
    """Write ``ctrl`` as a C header (static arrays + reset/update functions)."""
    path = _check_path(path, ".h")
    doc = export_dict(ctrl)
    d = doc["controller"]
    kind = d["kind"]
    nm = _c_ident(name or d["name"])
    NM = nm.upper()
    meas = doc["measurements"]
    inputs = d["input_names"]
    ny, nu = len(meas), len(inputs)
    ctl = d.get("controlled", [])
    nc = len(ctl)
    L: list[str] = []
    L.append(f"/* mtbctl controller export: {d['name']} ({kind}).\n")
    L.append(f" * Plant: {json.dumps(doc['plant'])[:400]}\n")
    L.append(f" * Sample time: {d['sample_time']} s. Software: {json.dumps(doc['software'])}\n")
    L.append(" * Call mtbctl_<name>_update once per sample with the measurements y (SI, order\n"
             " * of MTBCTL_<NAME>_MEASUREMENTS); it writes all plant inputs u (SI, order of\n"
             " * MTBCTL_<NAME>_INPUTS). Limits are not applied (converter/valve clip).\n */\n")
    L.append(f"#ifndef MTBCTL_{NM}_H\n#define MTBCTL_{NM}_H\n\n")
    L.append(f"#define MTBCTL_{NM}_NY {ny}\n#define MTBCTL_{NM}_NU {nu}\n")
    L.append(f"#define MTBCTL_{NM}_SAMPLE_TIME {float(d['sample_time'] or 0.0):.17g}\n")
    L.append(f"#define MTBCTL_{NM}_MEASUREMENTS \"{','.join(meas)}\"\n")
    L.append(f"#define MTBCTL_{NM}_INPUTS \"{','.join(inputs)}\"\n\n")
    L.append(_c_array(f"mtbctl_{nm}_u_op", d["u_op"][0] if kind == "scheduled" else d["u_op"]))
    L.append(f"static const int mtbctl_{nm}_controlled[{max(nc, 1)}] = "
             f"{{{', '.join(map(str, ctl)) or '0'}}};\n")
    nx = 1
    if kind == "lqg":
        k = d["kalman"]
        nx = len(d["x_op"])
        for key in ("F", "B", "H", "D", "M", "y_op"):
            L.append(_c_array(f"mtbctl_{nm}_{key}", k[key]))
        L.append(_c_array(f"mtbctl_{nm}_K", d["K"]))
        L.append(_c_array(f"mtbctl_{nm}_x0_hat", d["x0_hat"]))
    elif kind == "state_feedback":
        L.append(_c_array(f"mtbctl_{nm}_K", d["K"]))
        L.append(_c_array(f"mtbctl_{nm}_x_op", d["x_op"]))
    elif kind == "output_feedback":
        L.append(_c_array(f"mtbctl_{nm}_G", d["G"]))
        L.append(_c_array(f"mtbctl_{nm}_y_op", d["y_op"]))
    elif kind == "scheduled":
        nv = len(d["v_grid"])
        L.append(f"#define MTBCTL_{NM}_NV {nv}\n")
        L.append(_c_array(f"mtbctl_{nm}_v_grid", d["v_grid"]))
        L.append(_c_array(f"mtbctl_{nm}_K", d["K"]))
        L.append(_c_array(f"mtbctl_{nm}_x_op", d["x_op"]))
        L.append(_c_array(f"mtbctl_{nm}_u_opv", d["u_op"]))
    L.append(f"\ntypedef struct {{ double xhat[{nx}]; double u_prev[{max(nu, 1)}]; }} "
             f"mtbctl_{nm}_state;\n\n")
    L.append(f"static void mtbctl_{nm}_reset(mtbctl_{nm}_state *s)\n{{\n    int i;\n")
    if kind == "lqg":
        L.append(f"    for (i = 0; i < {nx}; ++i) s->xhat[i] = mtbctl_{nm}_x0_hat[i];\n")
    else:
        L.append("    s->xhat[0] = 0.0;\n")
    L.append(f"    for (i = 0; i < {nu}; ++i) s->u_prev[i] = mtbctl_{nm}_u_op[i];\n}}\n\n")
    L.append(f"static void mtbctl_{nm}_update(mtbctl_{nm}_state *s, const double *y, double *u)"
             "\n{\n    int i, j;\n")
    if kind == "scheduled":
        ns = ny - 1
        L.append(f"""    double v = y[{ns}], w = 0.0, Kv, xv;
    int j0 = 0, j1 = 0;
    if (v > mtbctl_{nm}_v_grid[0] && MTBCTL_{NM}_NV > 1) {{
        if (v >= mtbctl_{nm}_v_grid[MTBCTL_{NM}_NV - 1]) {{ j0 = j1 = MTBCTL_{NM}_NV - 1; }}
        else {{
            while (j0 < MTBCTL_{NM}_NV - 2 && v >= mtbctl_{nm}_v_grid[j0 + 1]) ++j0;
            j1 = j0 + 1;
            w = (v - mtbctl_{nm}_v_grid[j0]) / (mtbctl_{nm}_v_grid[j1] - mtbctl_{nm}_v_grid[j0]);
        }}
    }}
    for (i = 0; i < {nu}; ++i)
        u[i] = (1.0 - w) * mtbctl_{nm}_u_opv[j0][i] + w * mtbctl_{nm}_u_opv[j1][i];
    for (i = 0; i < {nc}; ++i) {{
        double acc = 0.0;
        for (j = 0; j < {ns}; ++j) {{
            Kv = (1.0 - w) * mtbctl_{nm}_K[j0][i][j] + w * mtbctl_{nm}_K[j1][i][j];
            xv = (1.0 - w) * mtbctl_{nm}_x_op[j0][j] + w * mtbctl_{nm}_x_op[j1][j];
            acc += Kv * (y[j] - xv);
        }}
        u[mtbctl_{nm}_controlled[i]] -= acc;
    }}
""")
    else:
        L.append(f"    for (i = 0; i < {nu}; ++i) u[i] = mtbctl_{nm}_u_op[i];\n")
    if kind == "state_feedback":
        L.append(f"""    for (i = 0; i < {nc}; ++i) {{
        double acc = 0.0;
        for (j = 0; j < {ny}; ++j) acc += mtbctl_{nm}_K[i][j] * (y[j] - mtbctl_{nm}_x_op[j]);
        u[mtbctl_{nm}_controlled[i]] -= acc;
    }}
""")
    elif kind == "output_feedback":
        L.append(f"""    for (i = 0; i < {nc}; ++i) {{
        double acc = 0.0;
        for (j = 0; j < {ny}; ++j) acc += mtbctl_{nm}_G[i][j] * (y[j] - mtbctl_{nm}_y_op[j]);
        u[mtbctl_{nm}_controlled[i]] += acc;
    }}
""")
    elif kind == "lqg":
        L.append(f"""    double z[{ny}], xu[{nx}], du[{nu}];
    for (i = 0; i < {ny}; ++i) {{
        double acc = y[i] - mtbctl_{nm}_y_op[i];
        for (j = 0; j < {nu}; ++j)
            acc -= mtbctl_{nm}_D[i][j] * (s->u_prev[j] - mtbctl_{nm}_u_op[j]);
        for (j = 0; j < {nx}; ++j) acc -= mtbctl_{nm}_H[i][j] * s->xhat[j];
        z[i] = acc;
    }}
    for (i = 0; i < {nx}; ++i) {{
        double acc = s->xhat[i];
        for (j = 0; j < {ny}; ++j) acc += mtbctl_{nm}_M[i][j] * z[j];
        xu[i] = acc;
    }}
    for (i = 0; i < {nc}; ++i) {{
        double acc = 0.0;
        for (j = 0; j < {nx}; ++j) acc += mtbctl_{nm}_K[i][j] * xu[j];
        u[mtbctl_{nm}_controlled[i]] -= acc;
    }}
    for (i = 0; i < {nu}; ++i) du[i] = u[i] - mtbctl_{nm}_u_op[i];
    for (i = 0; i < {nx}; ++i) {{
        double acc = 0.0;
        for (j = 0; j < {nx}; ++j) acc += mtbctl_{nm}_F[i][j] * xu[j];
        for (j = 0; j < {nu}; ++j) acc += mtbctl_{nm}_B[i][j] * du[j];
        s->xhat[i] = acc;
    }}
""")
    L.append(f"    for (i = 0; i < {nu}; ++i) s->u_prev[i] = u[i];\n")
    L.append("    (void)y; (void)j;\n}\n\n")
    L.append(f"#endif /* MTBCTL_{NM}_H */\n")
    text = "".join(L)
    with _atomic(path, force) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return path


def export_controller(ctrl, path: str | Path, fmt: str | None = None,
                      force: bool = False) -> Path:
    """Export ``ctrl`` to ``path`` in ``fmt`` (json, mat, c; default from the suffix)."""
    path = Path(path)
    if fmt is None:
        fmt = {".json": "json", ".mat": "mat", ".h": "c"}.get(path.suffix.lower())
    if fmt not in EXPORT_FORMATS:
        raise DesignError(f"export format {fmt!r} is unknown; expected one of "
                          f"{', '.join(EXPORT_FORMATS)} (files .json, .mat, .h)")
    return {"json": export_json, "mat": export_mat, "c": export_c}[fmt](ctrl, path, force)
