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
import tempfile
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from controllers.baselines import CurrentFeedback, NominalInput
from controllers.c_source import c_comment, c_double, c_ident, c_int, c_string
from controllers.errors import DesignError
from controllers.lqr import StateFeedback
from controllers.mpc import LinearMPC
from controllers.observer import LQGController
from controllers.scheduling import ScheduledController
from controllers.washout import Washout
from plant.atomic_io import atomic_target, dumps_json, to_jsonable
from plant.errors import MtbError, unknown_choice
from plant.units import ms_to_kmh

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
    "washout": Washout,
    "mpc": LinearMPC,
}


def _kinds() -> dict:
    """Controller kinds by name; ``policy`` (RL, controllers/rl) is imported lazily."""
    from controllers.rl.policy import PolicyController

    return {**_KINDS, "policy": PolicyController}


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
    core = d
    while core["kind"] == "washout":
        core = core["inner"]
    state_names = core.get("state_names") or (
        core["measurements"] if core["kind"] == "state_feedback" else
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
    if core["kind"] == "scheduled":
        doc["schedule"] = {"variable": "v_vcl",
                           "v_grid_kmh": [ms_to_kmh(v) for v in core["v_grid"]],
                           "interpolation": "linear in v_vcl between grid speeds, held "
                                            "outside the grid (K, x_op, u_op)",
                           "mu_level": design.get("mu_level")}
    else:
        doc["operating_point"] = _jsonable(design.get("operating_point", {}))
    return doc


def controller_from_dict(doc: Mapping[str, Any]):
    """Rebuild a controller from an export document (or its ``controller`` part)."""
    d = doc.get("controller", doc)
    kinds = _kinds()
    kind = d.get("kind")
    if kind not in kinds:
        raise unknown_choice("controller kind", kind, kinds, error=DesignError)
    if kind == "washout":  # the wrapped controller is an export document of its own
        return Washout.from_dict(d, doc.get("design"), inner=controller_from_dict(d["inner"]))
    return kinds[kind].from_dict(d, doc.get("design"))


def _check_path(path: str | Path, suffix: str) -> Path:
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


def _mat_name(name: str) -> str:
    """A valid MATLAB variable name (letters, digits, _; starts with a letter)."""
    s = re.sub(r"[^0-9a-zA-Z_]", "_", name)
    return s if s[:1].isalpha() else f"v_{s}"


def _mat_vars(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = _mat_name(f"{prefix}{k}")
        if isinstance(v, Mapping):
            out.update(_mat_vars(v, f"{key}_"))
        elif isinstance(v, list | tuple) and v and all(isinstance(s, str) for s in v):
            out[key] = np.array(v, dtype=object)
        elif isinstance(v, list | tuple):
            try:
                arr = np.array([complex(e["re"], e["im"]) if isinstance(e, dict) else e
                                for e in v]) if v and isinstance(v[0], dict) else np.asarray(v)
            except ValueError:  # ragged (e.g. the layers of a policy): one variable each
                out.update(_mat_vars({str(i): e for i, e in enumerate(v)}, f"{key}_"))
                continue
            if arr.dtype == object:
                out[key] = np.array([str(e) for e in v], dtype=object)
                continue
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


def _c_array(name: str, a, ctype: str = "static const double") -> str:
    a = np.asarray(a, dtype=float)
    dims = "".join(f"[{max(n, 1)}]" for n in a.shape) or "[1]"

    def fmt(x):
        if x.ndim == 0:
            return c_double(x)
        if x.size == 0:
            return "0.0"
        return "{" + ", ".join(fmt(v) for v in x) + "}"

    body = fmt(a) if a.ndim else "{" + fmt(a) + "}"
    return f"{ctype} {name}{dims} = {body};\n"


def _c_int_array(name: str, values) -> str:
    vals = [c_int(v) for v in values] or ["0"]
    return f"static const int {name}[{len(vals)}] = {{{', '.join(vals)}}};\n"


def _c_strings(name: str, values) -> str:
    vals = [c_string(v) for v in values] or ['""']
    return f"static const char *const {name}[{len(vals)}] = {{{', '.join(vals)}}};\n"


def _c_block(d: Mapping[str, Any], nm: str, ny: int) -> str:
    """Arrays, state type, reset and update of one controller (``d`` = its
    ``to_dict``) under the identifier prefix ``mtbctl_<nm>``; ``ny`` measurements."""
    kind = d["kind"]
    if kind not in ("state_feedback", "lqg", "scheduled", "output_feedback", "none",
                    "washout", "policy"):
        raise DesignError(f"controller kind {kind!r} has no C header export (JSON and "
                          ".mat only)")
    p = f"mtbctl_{nm}"
    inputs = d["input_names"]
    nu = len(inputs)
    ctl = [c_int(i) for i in d.get("controlled", [])]
    nc = len(ctl)
    L: list[str] = []
    if kind == "washout":
        inner = d["inner"]
        L.append(_c_block(inner, f"{nm}_inner", ny))
        L.append(_c_array(f"{p}_y_op", d["y_op"]))
        a = float(d["a"])
        L.append(f"static const double {p}_a = {c_double(a)};\n")
        L.append(f"static const double {p}_one_minus_a = {c_double(1.0 - a)};\n")
        L.append(f"\ntypedef struct {{ {p}_inner_state inner; double z[{max(ny, 1)}]; "
                 f"int started; }} {p}_state;\n\n")
        L.append(f"static void {p}_reset({p}_state *s)\n{{\n"
                 f"    int i;\n    {p}_inner_reset(&s->inner);\n"
                 f"    for (i = 0; i < {max(ny, 1)}; ++i) s->z[i] = 0.0;\n"
                 "    s->started = 0;\n}\n\n")
        # unfiltered measurements (and a scheduled inner's speed) go through as they are
        keep = [m in d.get("unfiltered", ()) for m in d["measurements"]]
        if inner["kind"] == "scheduled":  # schedule variable unfiltered, op at its value
            keep[-1] = True
            op_line = f"    {p}_inner_measurement_op(y, yop);\n"
            op = "yop[i]"
            decl = f"    double yop[{max(ny, 1)}];\n"
        else:
            op_line, op, decl = "", f"{p}_y_op[i]", ""
        keep_expr = f"{op} + (y[i] - s->z[i])"
        if any(keep):
            L.append(_c_int_array(f"{p}_keep", [int(k) for k in keep]))
            keep_expr = f"{p}_keep[i] ? y[i] : {keep_expr}"
        L.append(f"""static void {p}_update({p}_state *s, const double *y, double *u)
{{
{decl}    double yw[{max(ny, 1)}];
    int i;
    if (!s->started) {{
        for (i = 0; i < {ny}; ++i) s->z[i] = y[i];
        s->started = 1;
    }}
{op_line}    for (i = 0; i < {ny}; ++i) yw[i] = {keep_expr};
    {p}_inner_update(&s->inner, yw, u);
    for (i = 0; i < {ny}; ++i) s->z[i] = {p}_a * s->z[i] + {p}_one_minus_a * y[i];
}}

""")
        return "".join(L)
    if kind == "policy":
        return _c_policy_block(d, nm, ny)
    L.append(_c_array(f"{p}_u_op", d["u_op"][0] if kind == "scheduled" else d["u_op"]))
    L.append(f"static const int {p}_controlled[{max(nc, 1)}] = "
             f"{{{', '.join(ctl) or '0'}}};\n")
    nx = 1
    if kind == "lqg":
        k = d["kalman"]
        nx = len(d["x_op"])
        for key in ("F", "B", "H", "D", "M", "y_op"):
            L.append(_c_array(f"{p}_{key}", k[key]))
        L.append(_c_array(f"{p}_K", d["K"]))
        L.append(_c_array(f"{p}_x0_hat", d["x0_hat"]))
    elif kind == "state_feedback":
        L.append(_c_array(f"{p}_K", d["K"]))
        L.append(_c_array(f"{p}_x_op", d["x_op"]))
    elif kind == "output_feedback":
        L.append(_c_array(f"{p}_G", d["G"]))
        L.append(_c_array(f"{p}_y_op", d["y_op"]))
    elif kind == "scheduled":
        nv = len(d["v_grid"])
        L.append(f"#define {p.upper()}_NV {nv}\n")
        L.append(_c_array(f"{p}_v_grid", d["v_grid"]))
        L.append(_c_array(f"{p}_K", d["K"]))
        L.append(_c_array(f"{p}_x_op", d["x_op"]))
        L.append(_c_array(f"{p}_u_opv", d["u_op"]))
        NV = f"{p.upper()}_NV"
        ns = ny - 1
        # grid interpolation, held beyond the ends (controllers.scheduling.grid_weights)
        L.append(f"""
static inline void {p}_weights(double v, int *j0, int *j1, double *w)
{{
    *j0 = 0; *j1 = 0; *w = 0.0;
    if (v > {p}_v_grid[0] && {NV} > 1) {{
        if (v >= {p}_v_grid[{NV} - 1]) {{ *j0 = *j1 = {NV} - 1; }}
        else {{
            while (*j0 < {NV} - 2 && v >= {p}_v_grid[*j0 + 1]) ++*j0;
            *j1 = *j0 + 1;
            *w = (v - {p}_v_grid[*j0]) / ({p}_v_grid[*j1] - {p}_v_grid[*j0]);
        }}
    }}
}}

/* operating-point measurements at the speed y[{ns}]: states, then the speed */
static inline void {p}_measurement_op(const double *y, double *yop)
{{
    int j, j0, j1;
    double w;
    {p}_weights(y[{ns}], &j0, &j1, &w);
    for (j = 0; j < {ns}; ++j) yop[j] = (1.0 - w) * {p}_x_op[j0][j] + w * {p}_x_op[j1][j];
    yop[{ns}] = y[{ns}];
}}
""")
    L.append(f"\ntypedef struct {{ double xhat[{nx}]; double u_prev[{max(nu, 1)}]; }} "
             f"{p}_state;\n\n")
    L.append(f"static void {p}_reset({p}_state *s)\n{{\n    int i;\n")
    if kind == "lqg":
        L.append(f"    for (i = 0; i < {nx}; ++i) s->xhat[i] = {p}_x0_hat[i];\n")
    else:
        L.append("    s->xhat[0] = 0.0;\n")
    L.append(f"    for (i = 0; i < {nu}; ++i) s->u_prev[i] = {p}_u_op[i];\n}}\n\n")
    L.append(f"static void {p}_update({p}_state *s, const double *y, double *u)"
             "\n{\n    int i, j;\n")
    if kind == "scheduled":
        ns = ny - 1
        L.append(f"""    double v = y[{ns}], w, Kv, xv;
    int j0, j1;
    {p}_weights(v, &j0, &j1, &w);
    for (i = 0; i < {nu}; ++i)
        u[i] = (1.0 - w) * {p}_u_opv[j0][i] + w * {p}_u_opv[j1][i];
    for (i = 0; i < {nc}; ++i) {{
        double acc = 0.0;
        for (j = 0; j < {ns}; ++j) {{
            Kv = (1.0 - w) * {p}_K[j0][i][j] + w * {p}_K[j1][i][j];
            xv = (1.0 - w) * {p}_x_op[j0][j] + w * {p}_x_op[j1][j];
            acc += Kv * (y[j] - xv);
        }}
        u[{p}_controlled[i]] -= acc;
    }}
""")
    else:
        L.append(f"    for (i = 0; i < {nu}; ++i) u[i] = {p}_u_op[i];\n")
    if kind == "state_feedback":
        L.append(f"""    for (i = 0; i < {nc}; ++i) {{
        double acc = 0.0;
        for (j = 0; j < {ny}; ++j) acc += {p}_K[i][j] * (y[j] - {p}_x_op[j]);
        u[{p}_controlled[i]] -= acc;
    }}
""")
    elif kind == "output_feedback":
        L.append(f"""    for (i = 0; i < {nc}; ++i) {{
        double acc = 0.0;
        for (j = 0; j < {ny}; ++j) acc += {p}_G[i][j] * (y[j] - {p}_y_op[j]);
        u[{p}_controlled[i]] += acc;
    }}
""")
    elif kind == "lqg":
        L.append(f"""    double z[{ny}], xu[{nx}], du[{nu}];
    for (i = 0; i < {ny}; ++i) {{
        double acc = y[i] - {p}_y_op[i];
        for (j = 0; j < {nu}; ++j)
            acc -= {p}_D[i][j] * (s->u_prev[j] - {p}_u_op[j]);
        for (j = 0; j < {nx}; ++j) acc -= {p}_H[i][j] * s->xhat[j];
        z[i] = acc;
    }}
    for (i = 0; i < {nx}; ++i) {{
        double acc = s->xhat[i];
        for (j = 0; j < {ny}; ++j) acc += {p}_M[i][j] * z[j];
        xu[i] = acc;
    }}
    for (i = 0; i < {nc}; ++i) {{
        double acc = 0.0;
        for (j = 0; j < {nx}; ++j) acc += {p}_K[i][j] * xu[j];
        u[{p}_controlled[i]] -= acc;
    }}
    for (i = 0; i < {nu}; ++i) du[i] = u[i] - {p}_u_op[i];
    for (i = 0; i < {nx}; ++i) {{
        double acc = 0.0;
        for (j = 0; j < {nx}; ++j) acc += {p}_F[i][j] * xu[j];
        for (j = 0; j < {nu}; ++j) acc += {p}_B[i][j] * du[j];
        s->xhat[i] = acc;
    }}
""")
    L.append(f"    for (i = 0; i < {nu}; ++i) s->u_prev[i] = u[i];\n")
    L.append("    (void)y; (void)j;\n}\n\n")
    return "".join(L)


def _c_policy_block(d: Mapping[str, Any], nm: str, ny: int) -> str:
    """An exported RL policy (controllers/rl/policy.py ``PolicyController``) in C.

    Same arithmetic as the Python controller: measurements normalised in double,
    clipped and rounded to float, the observation history shifted (filled with the
    first observation), the MLP in float (like torch / the float32 numpy forward), the
    commands ``nom + a * span`` in double.
    """
    from controllers.rl.export import ExportedPolicy

    p = f"mtbctl_{nm}"
    pol = ExportedPolicy.from_dict({**d["policy"], "meta": {}})
    n_stack = int(c_int(d["obs_stack"]))
    if pol.n_obs != ny * n_stack:
        raise DesignError(f"policy takes {pol.n_obs} observations, not {ny} measurements x "
                          f"obs_stack {n_stack}")
    nu = len(d["input_names"])
    n_act = pol.n_act
    hp_a = d.get("obs_highpass_a")
    L = [_c_array(f"{p}_u_op", d["u_nom"]),
         _c_int_array(f"{p}_controlled", d["controlled"]),
         _c_array(f"{p}_obs_offset", d["obs_offset"]),
         _c_array(f"{p}_obs_inv_scale", d["obs_inv_scale"]),
         _c_array(f"{p}_cmd_nom", d["cmd_nom"]),
         _c_array(f"{p}_cmd_span", d["cmd_span"]),
         f"static const double {p}_obs_clip = {c_double(d['obs_clip'])};\n"]
    if hp_a is not None:
        L.append(f"static const double {p}_obs_hp_a = {c_double(hp_a)};\n")
    with tempfile.TemporaryDirectory() as tmp:
        pol.to_c_header(Path(tmp) / "p.h", prefix=f"{p}_net")
        net = (Path(tmp) / "p.h").read_text(encoding="utf-8")
    # the network's own header, without its include guard (this file has one)
    body = [ln for ln in net.splitlines()
            if not ln.startswith(("#ifndef", "#endif", f"#define {p.upper()}_NET_H"))]
    L.append("\n".join(body) + "\n")
    n_obs = pol.n_obs
    L.append(f"\ntypedef struct {{ float obs[{n_obs}]; double z[{ny}]; int started; }} "
             f"{p}_state;\n\n")
    L.append(f"static void {p}_reset({p}_state *s)\n{{\n    int i;\n"
             f"    for (i = 0; i < {n_obs}; ++i) s->obs[i] = 0.0f;\n"
             f"    for (i = 0; i < {ny}; ++i) s->z[i] = 0.0;\n"
             "    s->started = 0;\n}\n\n")
    # the washout of a policy trained on high-passed observations (obs_highpass_tau):
    # h = clip(o - z), z <- a z + (1 - a) o, z starting at the first o
    hp = "" if hp_a is None else f"""
    for (i = 0; i < {ny}; ++i) {{
        double o_i = (double)o[i], h;
        if (!s->started) s->z[i] = o_i;
        h = o_i - s->z[i];
        h = h > {p}_obs_clip ? {p}_obs_clip : (h < -{p}_obs_clip ? -{p}_obs_clip : h);
        s->z[i] = {p}_obs_hp_a * s->z[i] + (1.0 - {p}_obs_hp_a) * o_i;
        o[i] = (float)h;
    }}"""
    L.append(f"""static void {p}_update({p}_state *s, const double *y, double *u)
{{
    float o[{ny}], act[{n_act}];
    int i, k;
    for (i = 0; i < {ny}; ++i) {{
        double t = (y[i] - {p}_obs_offset[i]) * {p}_obs_inv_scale[i];
        t = t > {p}_obs_clip ? {p}_obs_clip : (t < -{p}_obs_clip ? -{p}_obs_clip : t);
        o[i] = (float)t;
    }}{hp}
    if (!s->started) {{
        for (k = 0; k < {n_stack}; ++k)
            for (i = 0; i < {ny}; ++i) s->obs[k * {ny} + i] = o[i];
        s->started = 1;
    }} else {{
        for (i = 0; i < {(n_stack - 1) * ny}; ++i) s->obs[i] = s->obs[i + {ny}];
        for (i = 0; i < {ny}; ++i) s->obs[{(n_stack - 1) * ny} + i] = o[i];
    }}
    {p}_net_forward(s->obs, act);
    for (i = 0; i < {nu}; ++i) u[i] = {p}_u_op[i];
    for (i = 0; i < {n_act}; ++i)
        u[{p}_controlled[i]] = {p}_cmd_nom[i] + (double)act[i] * {p}_cmd_span[i];
}}

""")
    return "".join(L)


def _c_units(names, units: Mapping[str, str]) -> list[str]:
    return [str(units.get(n, "")) for n in names]


def c_header_text(ctrl, name: str | None = None) -> str:
    """The C header of ``ctrl`` (see the module docstring) as text.

    Every name, unit and metadata text is escaped (controllers/c_source.py): nothing a
    controller name, signal name or loaded export holds can end a comment or a string
    literal, so a crafted name cannot inject code.
    """
    doc = export_dict(ctrl)
    d = doc["controller"]
    nm = c_ident(name or d["name"])
    NM = nm.upper()
    meas = list(doc["measurements"])
    inputs = list(d["input_names"])
    ny, nu = len(meas), len(inputs)
    units = doc.get("units") or {}
    st = d["sample_time"]
    op = doc.get("operating_point") or doc.get("schedule") or {}
    L = [
        f"/* mtbctl controller export: {c_comment(d['name'])} ({c_comment(d['kind'])}).\n",
        f" * Plant: {c_comment(json.dumps(doc['plant'], sort_keys=True))}\n",
        f" * Operating point: {c_comment(json.dumps(_op_summary(op), sort_keys=True))}\n",
        f" * Sample time: {c_comment(st)} s, "
        f"{'continuous design' if doc['continuous'] else 'discrete'}.\n",
        f" * Software: {c_comment(json.dumps(doc['software'], sort_keys=True))}\n",
        " * Call mtbctl_<name>_update once per sample with the measurements y (SI, order\n"
        " * of MTBCTL_<NAME>_MEASUREMENTS); it writes all plant inputs u (SI, order of\n"
        " * MTBCTL_<NAME>_INPUTS). Limits are not applied (converter/valve clip).\n */\n",
        f"#ifndef MTBCTL_{NM}_H\n#define MTBCTL_{NM}_H\n\n",
    ]
    if d["kind"] == "policy":
        L.append("#include <math.h>\n\n")
    L.append(f"#define MTBCTL_{NM}_NY {ny}\n#define MTBCTL_{NM}_NU {nu}\n")
    L.append(f"#define MTBCTL_{NM}_SAMPLE_TIME {c_double(st or 0.0)}\n")
    L.append(f"#define MTBCTL_{NM}_DISCRETE {0 if doc['continuous'] else 1}\n")
    L.append(f"#define MTBCTL_{NM}_MEASUREMENTS {c_string(','.join(meas))}\n")
    L.append(f"#define MTBCTL_{NM}_INPUTS {c_string(','.join(inputs))}\n")
    L.append(f"#define MTBCTL_{NM}_NAME {c_string(d['name'])}\n\n")
    L.append(_c_strings(f"mtbctl_{nm}_measurement_names", meas))
    L.append(_c_strings(f"mtbctl_{nm}_measurement_units", _c_units(meas, units)))
    L.append(_c_strings(f"mtbctl_{nm}_input_names", inputs))
    L.append(_c_strings(f"mtbctl_{nm}_input_units", _c_units(inputs, units)))
    L.append("\n")
    L.append(_c_block(d, nm, ny))
    L.append(f"#endif /* MTBCTL_{NM}_H */\n")
    return "".join(L)


def _op_summary(op: Mapping[str, Any]) -> dict:
    """Scalar entries of an operating point / schedule (speed, mu, e_z ...)."""
    out: dict[str, Any] = {}
    for k, v in op.items():
        if isinstance(v, int | float | str | bool) or v is None:
            out[k] = v
        elif isinstance(v, list) and len(v) <= 16 and all(
                isinstance(e, int | float) for e in v):
            out[k] = v
    return out


def export_c(ctrl, path: str | Path, force: bool = False, name: str | None = None) -> Path:
    """Write ``ctrl`` as a C header (static arrays + reset/update functions)."""
    path = _check_path(path, ".h")
    text = c_header_text(ctrl, name)
    with _atomic(path, force) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return path


def export_controller(ctrl, path: str | Path, fmt: str | None = None,
                      force: bool = False) -> Path:
    """Export ``ctrl`` to ``path`` in ``fmt`` (json, mat, c; default from the suffix)."""
    path = Path(path)
    if fmt is None:
        fmt = {".json": "json", ".mat": "mat", ".h": "c"}.get(path.suffix.lower())
        if fmt is None:
            raise DesignError(f"export file {str(path)!r}: the suffix "
                              f"{path.suffix or '(none)'!r} names no format; use .json, .mat "
                              "or .h (or give the format: json, mat, c)")
    if fmt not in EXPORT_FORMATS:
        raise unknown_choice("export format", fmt, EXPORT_FORMATS, error=DesignError,
                             extra=" (files .json, .mat, .h)")
    return {"json": export_json, "mat": export_mat, "c": export_c}[fmt](ctrl, path, force)
