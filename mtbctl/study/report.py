"""The study report, built from the result store alone.

``build_report(DIR)`` reads ``DIR/study.sqlite`` (the study spec, its hash, software
versions, runs and every point with its parameters and outputs) and writes
``DIR/report/report.md``, ``report.html`` (self-contained) and ``points.csv`` (every
point's id, group, grid values, status and scalar outputs). Every number in the report
carries the id of the point it comes from, or is an aggregate whose inputs are listed by
point id in ``points.csv``.

Sections: study and provenance, runs, grid, failures, stability maps over two grid axes
(other axes reduced to their worst case, i.e. the maximum), sweeps over one axis, metric
bar charts per group, a Pareto plot of a vibration measure against brake force over all
designs/controllers, and extreme points per group.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from mtbctl.study.document import ReportDocument
from mtbctl.study.plots import (
    pareto_front,
    plot_bars,
    plot_pareto,
    plot_root_loci,
    plot_stability_maps,
    plot_sweep,
    plot_time_histories,
)
from mtbctl.study.store import StudyStore
from plant.atomic_io import atomic_write_text, owned_write, record_written
from plant.params import FIELD_SPECS

__all__ = ["PARETO_X", "PARETO_Y", "ReportPaths", "build_report", "column_label",
           "load_table"]

PARETO_X: tuple[str, ...] = ("braking.F_B_eq", "braking.F_B_mean", "steady_state.F_B")
"""Brake-force columns for the Pareto plot, first existing wins."""

PARETO_Y: tuple[str, ...] = ("braking.F_B_vib_rms", "eig.max_re")
"""Vibration-measure columns for the Pareto plot, first existing wins."""

_DEFAULT_METRIC = "eig.max_re"


@dataclass(frozen=True)
class ReportPaths:
    """Files written by :func:`build_report`."""

    markdown: Path
    html: Path
    csv: Path


@dataclass
class _Table:
    """Points of a study as columns (built from the store)."""

    meta: dict[str, str]
    spec: dict[str, Any]
    report: dict[str, Any]
    runs: list[dict]
    points: list[dict]
    axes: list[str]
    numeric_axes: list[str]
    groups: list[str]
    scalars: list[str]

    def group_of(self, p: dict) -> str:
        return p["group"]

    def column(self, name: str, pts: Sequence[dict] | None = None) -> np.ndarray:
        pts = self.points if pts is None else pts
        return np.array([p["scalars"].get(name, math.nan) for p in pts], dtype=float)


def column_label(name: str) -> str:
    """Axis label with unit for a grid axis or an output column."""
    if name == "speed_kmh":
        return "speed (km/h)"
    if name in FIELD_SPECS:
        unit = FIELD_SPECS[name].unit
        return f"{name} ({unit})" if unit != "-" else name
    if name.endswith(".freq_hz"):
        return f"{name} (Hz)"
    if name.startswith("eig.") and (name.endswith(".re") or name.startswith("eig.max_re")):
        return f"{name} (1/s)"
    leaf = name.split(".")[-1]
    if leaf.startswith("F_"):
        return f"{name} (N)"
    return name


def load_table(study_dir: str | Path) -> _Table:
    """Read a study folder's store into a column view (no study file needed)."""
    with StudyStore.open_existing(study_dir) as store:
        meta = store.meta()
        runs = store.runs()
        points = store.points()
    spec = json.loads(meta["spec"])
    report = json.loads(meta.get("report", "{}"))
    axes = [a[0] for a in spec["axes"]]
    # axes to map or sweep over: numeric with at least 3 values (shorter ones are split
    # into lines or reduced to their worst case)
    numeric = [a[0] for a in spec["axes"]
               if all(isinstance(v, int | float) for v in a[2]) and len(a[2]) >= 3]
    varying = [k for k, n in (("model", len(spec["models"])),
                              ("design", max(len(d) for d in spec["designs"].values())),
                              ("controller", len(spec["controllers"])),
                              ("scenario", len(spec["scenarios"])))
               if n > 1] or ["model"]
    for p in points:
        p["group"] = "/".join(str(p[k]) for k in varying)
    groups = list(dict.fromkeys(p["group"] for p in points))
    scalars = sorted({k for p in points for k in p["scalars"]})
    return _Table(meta, spec, report, runs, points, axes, numeric, groups, scalars)


def build_report(study_dir: str | Path, out_dir: str | Path | None = None) -> ReportPaths:
    """Build the Markdown/HTML report and the points CSV of a study folder.

    Parameters
    ----------
    study_dir : path
        Folder with ``study.sqlite``.
    out_dir : path, optional
        Where to write (default ``study_dir/report``).

    Returns
    -------
    ReportPaths
    """
    t = load_table(study_dir)
    out = Path(out_dir) if out_dir is not None else Path(study_dir) / "report"
    title = t.report.get("title") or f"Study {t.meta.get('name', '')}"
    doc = ReportDocument(title)
    _provenance(doc, t)
    if not t.points:
        doc.paragraph("No point is stored yet.")
    else:
        _failures(doc, t)
        metric = t.report.get("metric") or (_DEFAULT_METRIC if _DEFAULT_METRIC in t.scalars
                                            else t.scalars[0] if t.scalars else None)
        if metric is not None:
            _maps(doc, t, metric)
            _sweeps(doc, t, metric)
            _root_loci(doc, t)
            _time_histories(doc, t)
            _bars(doc, t, metric)
            _pareto(doc, t)
            _extremes(doc, t, metric)
    csv_path = _write_csv(out / "points.csv", t)
    doc.heading("All points")
    doc.paragraph(f"`points.csv` beside this report lists every stored point "
                  f"({len(t.points)}) with its point id, group, grid values, status and all "
                  f"{len(t.scalars)} scalar outputs; the full parameter set of each point is "
                  "in the store (`points.params`).")
    md, page = doc.write(out)
    return ReportPaths(md, page, csv_path)


# --- sections -------------------------------------------------------------------------


def _provenance(doc: ReportDocument, t: _Table) -> None:
    spec, meta = t.spec, t.meta
    if meta.get("description"):
        doc.paragraph(meta["description"])
    sw = json.loads(meta.get("software", "{}"))
    n_planned = int(meta.get("n_points", "0"))
    doc.table(["item", "value"], [
        ["study hash", meta["study_hash"]],
        ["preset", spec["preset"]],
        ["models", ", ".join(spec["models"])],
        ["designs", "; ".join(f"{m}: {', '.join(d)}" for m, d in spec["designs"].items())],
        ["controllers", ", ".join(spec["controllers"])],
        ["scenarios", ", ".join(spec["scenarios"]) or "-"],
        ["analyses", ", ".join(spec["analyses"])],
        ["fixed parameters", ", ".join(f"{k}={v}" for k, v in spec["params"].items()) or "-"],
        ["points stored / planned", f"{len(t.points)} / {n_planned}"],
        ["software", ", ".join(f"{k} {v}" for k, v in sw.items())],
        ["created", meta.get("created_at", "")],
    ], caption="Study and provenance (from the store)")
    doc.heading("Grid")
    doc.table(["axis", "n", "min", "max", "values"], [
        [a[0], len(a[2]), _minmax(a[2])[0], _minmax(a[2])[1],
         ", ".join(format(v, ".4g") if isinstance(v, float) else str(v) for v in a[2][:8])
         + (" ..." if len(a[2]) > 8 else "")]
        for a in spec["axes"]
    ])
    doc.heading("Runs")
    doc.table(["run", "executor", "chunks", "points", "status", "started", "finished",
               "mtbctl"],
              [[r["run_id"], r["executor"], r["n_chunks"], r["n_points"], r["status"],
                r["started_at"], r["finished_at"],
                json.loads(r["software"]).get("mtbctl", "?")] for r in t.runs],
              caption="Each run computes only the chunks missing from the store")


def _minmax(values: list) -> tuple[Any, Any]:
    if all(isinstance(v, int | float) for v in values):
        return min(values), max(values)
    return "-", "-"


def _failures(doc: ReportDocument, t: _Table) -> None:
    failed = [p for p in t.points if p["status"] != "ok"]
    if not failed:
        return
    doc.heading("Failed points")
    doc.paragraph(f"{len(failed)} of {len(t.points)} points have no result (shown grey in "
                  "the maps); the first ones:")
    doc.table(["point id", "group", "grid values", "reason"],
              [[p["point_id"], p["group"], _axes_text(p), p["error"]] for p in failed[:20]])


def _axes_text(p: dict) -> str:
    return ", ".join(f"{k}={format(v, '.4g') if isinstance(v, float) else v}"
                     for k, v in p["axes"].items())


def _axis_values(t: _Table, name: str) -> list:
    return next(a[2] for a in t.spec["axes"] if a[0] == name)


def _maps(doc: ReportDocument, t: _Table, metric: str) -> None:
    maps = t.report.get("maps")
    if maps is None:
        maps = [t.numeric_axes[:2]] if len(t.numeric_axes) >= 2 else []
    if not maps:
        return
    doc.heading("Stability maps")
    for k, m in enumerate(maps):
        xname, yname = m[0], m[1]
        col = m[2] if len(m) > 2 else metric
        if xname not in t.axes or yname not in t.axes or col not in t.scalars:
            doc.paragraph(f"Map {m} skipped: axes or column not in the store.")
            continue
        xs, ys = np.asarray(_axis_values(t, xname)), np.asarray(_axis_values(t, yname))
        xi = {v: i for i, v in enumerate(xs.tolist())}
        yi = {v: i for i, v in enumerate(ys.tolist())}
        panels, rows = {}, []
        for g in t.groups:
            z = np.full((len(ys), len(xs)), np.nan)
            arg = np.full(z.shape, -1)
            for p in t.points:
                if p["group"] != g:
                    continue
                v = p["scalars"].get(col, math.nan)
                i, j = yi[p["axes"][yname]], xi[p["axes"][xname]]
                if math.isfinite(v) and not (v <= z[i, j]):
                    z[i, j], arg[i, j] = v, p["point_id"]
            panels[g] = z
            fin = np.isfinite(z)
            if fin.any():
                imax = np.unravel_index(np.nanargmax(z), z.shape)
                imin = np.unravel_index(np.nanargmin(z), z.shape)
                rows.append([g, float(z[imin]), int(arg[imin]), float(z[imax]), int(arg[imax]),
                             f"{np.mean(z[fin] < 0):.0%}"])
        others = [a for a in t.axes if a not in (xname, yname)]
        caption = (f"{col} over {xname} and {yname}, one panel per group"
                   + (f"; each cell is the maximum (worst case) over {', '.join(others)}"
                      if others else "") + ". Blue: stable (< 0), red: unstable.")
        doc.figure(plot_stability_maps(xs, ys, panels, column_label(xname),
                                       column_label(yname), column_label(col)),
                   f"map_{k}_{xname}_{yname}", caption)
        doc.table(["group", f"min {col}", "point id", f"max {col}", "point id",
                   "cells < 0"], rows, caption=f"Extremes of the map of {col} (point ids in "
                   "the store)")


def _sweeps(doc: ReportDocument, t: _Table, metric: str) -> None:
    if len(t.numeric_axes) != 1:
        return
    xname = t.numeric_axes[0]
    xs = _axis_values(t, xname)
    # short axes (mu_level, a few kappa values ...) get their own lines while there are at
    # most 15 lines; the others are reduced to their worst case
    split, n_lines = [], len(t.groups)
    for a in t.spec["axes"]:
        if a[0] != xname and 1 < len(a[2]) <= 4 and n_lines * len(a[2]) <= 15:
            split.append(a[0])
            n_lines *= len(a[2])
    lines: dict[str, dict] = {}
    for p in t.points:
        label = p["group"] + "".join(f", {a}={p['axes'][a]}" for a in split)
        v = p["scalars"].get(metric, math.nan)
        cell = lines.setdefault(label, {})
        if math.isfinite(v):
            x = p["axes"][xname]
            cell[x] = max(cell.get(x, -math.inf), v)
    series = {k: np.asarray([c.get(x, math.nan) for x in xs]) for k, c in lines.items()}
    doc.heading(f"{metric} over {xname}")
    others = [a for a in t.axes if a != xname and a not in split]
    doc.figure(plot_sweep(np.asarray(xs), series, column_label(xname), column_label(metric),
                          zero_line=metric.startswith("eig.")),
               f"sweep_{xname}", f"{metric} over {xname} per group"
               + (f" (worst case over {', '.join(others)})" if others else ""))


def _root_loci(doc: ReportDocument, t: _Table) -> None:
    """Eigenvalues over the first numeric axis, the other numeric axes at their middle."""
    if not t.numeric_axes or not any("eig.re" in p["arrays"] for p in t.points):
        return
    xname = t.numeric_axes[0]
    fixed = {a: _axis_values(t, a)[len(_axis_values(t, a)) // 2] for a in t.axes
             if a != xname}
    panels: dict[str, tuple[list, list, list]] = {}
    ids = []
    for p in t.points:
        if "eig.re" not in p["arrays"] or any(p["axes"][a] != v for a, v in fixed.items()):
            continue
        x, re, fr = panels.setdefault(p["group"], ([], [], []))
        x.append(p["axes"][xname])
        re.append(p["arrays"]["eig.re"])
        fr.append(p["arrays"]["eig.freq_hz"])
        ids.append(p["point_id"])
    if not panels or len(panels) > 9:
        return
    doc.heading(f"Root loci over {xname}")
    at = ", ".join(f"{a}={format(v, '.4g') if isinstance(v, float) else v}"
                   for a, v in fixed.items())
    doc.figure(plot_root_loci({g: (np.asarray(x), r, f) for g, (x, r, f) in panels.items()},
                              column_label(xname)),
               f"root_loci_{xname}",
               f"Oscillatory eigenvalues over {xname}" + (f" at {at}" if at else "")
               + f" (point ids {min(ids)}-{max(ids)}, subset of points.csv)")


def _time_histories(doc: ReportDocument, t: _Table, max_groups: int = 4) -> None:
    """F_B(t) of the most and least vibrating braking run of each group."""
    key = "braking.F_B_vib_rms"
    runs = [p for p in t.points if "braking.history.F_B" in p["arrays"]]
    if not runs:
        return
    curves = {}
    for g in t.groups[:max_groups]:
        pts = [p for p in runs if p["group"] == g and math.isfinite(
            p["scalars"].get(key, math.nan))]
        if not pts:
            continue
        pts.sort(key=lambda p: p["scalars"][key])
        for tag, p in (("most", pts[-1]), ("least", pts[0])) if len(pts) > 1 else (
                ("only", pts[0]),):
            label = (f"{g}, {tag} vibrating: point {p['point_id']} ({_axes_text(p)}; "
                     f"scenario {p['scenario']}), F_B vibration RMS "
                     f"{p['scalars'][key]:.4g} N")
            curves[label] = (np.asarray(p["arrays"]["braking.history.t"]),
                             np.asarray(p["arrays"]["braking.history.F_B"]))
    if not curves:
        return
    doc.heading("Braking time histories")
    doc.figure(plot_time_histories(curves, "t (s)", "F_B (N)"), "time_histories",
               "Brake force F_B(t) (decimated) of the most and least vibrating braking run "
               "per group")


def _bars(doc: ReportDocument, t: _Table, metric: str) -> None:
    cols = t.report.get("bars")
    if cols is None:
        cols = [c for c in (metric, "steady_state.F_B") if c in t.scalars]
        cols += [c for c in t.scalars if c.startswith("braking.") and c not in cols][:6]
    if not cols:
        return
    doc.heading("Metrics per group")
    for col in cols:
        if col not in t.scalars:
            doc.paragraph(f"Column `{col}` is not in the store; bar chart skipped.")
            continue
        labels, mean, lo, hi, rows = [], [], [], [], []
        for g in t.groups:
            pts = [p for p in t.points if p["group"] == g]
            v = t.column(col, pts)
            fin = np.isfinite(v)
            if not fin.any():
                continue
            imin, imax = int(np.nanargmin(v)), int(np.nanargmax(v))
            labels.append(g)
            mean.append(float(np.nanmean(v)))
            lo.append(float(v[imin]))
            hi.append(float(v[imax]))
            rows.append([g, int(fin.sum()), mean[-1], lo[-1], pts[imin]["point_id"], hi[-1],
                         pts[imax]["point_id"]])
        if not labels:
            continue
        doc.figure(plot_bars(labels, mean, lo, hi, column_label(col)), f"bars_{col}",
                   f"{col} per group over all its points")
        doc.table(["group", "points", "mean", "min", "point id", "max", "point id"], rows,
                  caption=f"{col} per group (means over the points of the group)")


def _pareto(doc: ReportDocument, t: _Table) -> None:
    given = t.report.get("pareto")
    xcol = given[0] if given else next((c for c in PARETO_X if c in t.scalars), None)
    ycol = given[1] if given else next((c for c in PARETO_Y if c in t.scalars), None)
    if xcol not in t.scalars or ycol not in t.scalars:
        return
    groups = {}
    for g in t.groups:
        pts = [p for p in t.points if p["group"] == g]
        groups[g] = (t.column(xcol, pts), t.column(ycol, pts))
    doc.heading("Pareto: vibration against brake force")
    doc.figure(plot_pareto(groups, column_label(xcol), column_label(ycol)), "pareto",
               f"{ycol} against {xcol} for every point and group; dashed: the points no "
               "other point beats in both")
    x, y = t.column(xcol), t.column(ycol)
    front = pareto_front(x, y)
    doc.table(["point id", "group", "grid values", xcol, ycol],
              [[t.points[i]["point_id"], t.points[i]["group"], _axes_text(t.points[i]),
                float(x[i]), float(y[i])] for i in front[:25]],
              caption=f"Pareto-optimal points ({len(front)}; first 25)")


def _extremes(doc: ReportDocument, t: _Table, metric: str) -> None:
    doc.heading(f"Least and most stable points ({metric})")
    rows = []
    for g in t.groups:
        pts = [p for p in t.points if p["group"] == g]
        v = t.column(metric, pts)
        if not np.isfinite(v).any():
            continue
        order = np.argsort(np.where(np.isfinite(v), v, np.inf))
        for label, i in (("min", order[0]), ("max", int(np.nanargmax(v)))):
            p = pts[i]
            rows.append([g, label, p["point_id"], _axes_text(p), float(v[i])])
    doc.table(["group", "", "point id", "grid values", metric], rows)


def _write_csv(path: Path, t: _Table) -> Path:
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["point_id", "group", "model", "design", "controller", "scenario", *t.axes,
                "status", *t.scalars])
    for p in t.points:
        w.writerow([p["point_id"], p["group"], p["model"], p["design"], p["controller"],
                    p["scenario"] or "", *[p["axes"].get(a, "") for a in t.axes],
                    p["status"], *[_csv_num(p["scalars"].get(c)) for c in t.scalars]])
    written = atomic_write_text(path, buf.getvalue(), owned_write(path.parent, path.name))
    record_written(path.parent, [path.name])
    return written


def _csv_num(v: float | None) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return ""
    return repr(float(v))

