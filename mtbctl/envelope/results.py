"""Envelope results: into the study store, the study report, and an envelope report.

Each optimised design (Pareto points, smallest changes, the original) is one stored point
of the study store (``DIR/study.sqlite``, docs/studies.md), so ``mtbctl study report DIR``
and SQLite queries work on it; the frame verification is stored as points of the model
``four-magnet``. :func:`write_envelope_report` adds ``DIR/report/envelope.md`` (and
``.html``) with the Pareto front, the smallest changes, the frame verification and the
active alternatives.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from mtbctl.envelope.optimize import ParetoPoint
from mtbctl.envelope.spec import EnvelopeSpec
from mtbctl.study.document import ReportDocument
from mtbctl.study.errors import StudyError
from mtbctl.study.report import build_report
from mtbctl.study.spec import PointSpec
from mtbctl.study.store import ChunkResult, PointResult, StudyStore

__all__ = ["plot_front", "result_payload", "store_results", "write_envelope_report"]


@dataclass
class _StoreSpec:
    """What :meth:`StudyStore.open_for_run` needs of a study, for an envelope."""

    spec: EnvelopeSpec
    n_points: int
    axes: list = field(default_factory=list)

    name = property(lambda self: self.spec.name)
    description = property(lambda self: self.spec.description)
    source = property(lambda self: self.spec.source)
    path = property(lambda self: self.spec.path)
    hash = property(lambda self: self.spec.hash)
    n_chunks = 1

    @property
    def report(self) -> dict:
        return {"title": self.spec.report.get("title") or f"Envelope {self.spec.name}",
                "metric": "opt.max_re", "pareto": ["opt.F_B_mean", "opt.max_re"]}

    def canonical(self) -> dict:
        return {**self.spec.canonical(), "axes": self.axes,
                "models": ["four-magnet-lever", "four-magnet"],
                "designs": {"four-magnet-lever": list(self.spec.wirings),
                            "four-magnet": list(self.spec.wirings)},
                "controllers": ["passive"], "scenarios": [],
                "analyses": ["optimize (lever)", "stability_map (frame)"]}


def _point_scalars(pt: ParetoPoint, F_ref: float) -> dict[str, float]:
    out = {"opt.F_B_mean": pt.F_B_mean, "opt.max_re": pt.max_re,
           "opt.margin_required": pt.margin, "opt.margin_achieved": -pt.max_re,
           "opt.feasible": float(pt.feasible), "opt.F_B_rel": pt.F_B_mean / F_ref,
           "opt.evaluations": float(pt.iterations)}
    out.update({f"design.{k}": v for k, v in pt.theta.items()})
    return out


def store_results(out_dir: str | Path, spec: EnvelopeSpec, result: dict[str, Any],
                  verification: dict[str, dict] | None = None) -> Path:
    """Write every optimised design (and the frame verification) into the study store.

    Raises
    ------
    StudyError
        If ``out_dir`` already holds results (of this or another envelope): results are
        never mixed or overwritten.
    """
    base: ParetoPoint = result["baseline"]
    rows: list[tuple[str, str, ParetoPoint]] = [("original", "lever", base)]
    rows += [("pareto", "lever", p) for p in result["points"]]
    rows += [("min_change", "lever", p) for p in result.get("min_change", [])]
    specs, results = [], []
    for pid, (kind, _, pt) in enumerate(rows):
        axes = {"kind": kind, "margin": pt.margin, "wiring": pt.wiring}
        specs.append(PointSpec(pid, 0, "four-magnet-lever", pt.wiring, "passive", None, axes,
                               {"design": pt.theta, "worst_point": pt.worst_point,
                                "solver": pt.solver}, spec.seed))
        results.append(PointResult(pid, "ok" if math.isfinite(pt.max_re) else "failed",
                                   None, _point_scalars(pt, base.F_B_mean), {}))
    for name, ver in (verification or {}).items():
        pid = len(specs)
        axes = {"kind": f"frame-{name}", "margin": -ver["max_re"],
                "wiring": ver["design"]["wiring"]}
        specs.append(PointSpec(pid, 0, "four-magnet", ver["design"]["wiring"], "passive",
                               None, axes, {"design": ver["design"], "worst": ver["worst"]},
                               spec.seed))
        results.append(PointResult(pid, "ok", None, {
            "opt.F_B_mean": ver["F_B_mean"], "opt.max_re": ver["max_re"],
            "frame.unstable_points": float(ver["unstable_points"]),
            "frame.max_re_asym2": float(ver.get("max_re_asym2", float("nan"))),
            "frame.n_points": float(ver["n_points"]),
            **{f"design.{k}": float(v) for k, v in ver["design"].items() if k != "wiring"}},
            {"frame.max_re_grid": [ver["per_level"][m]["max_re_grid"]
                                   for m in ver["per_level"]]}))
    margins = sorted({s.axes["margin"] for s in specs})
    st = _StoreSpec(spec, len(specs), [
        ["kind", {"values": sorted({s.axes["kind"] for s in specs})},
         sorted({s.axes["kind"] for s in specs})],
        ["margin", {"values": margins}, margins],
        ["wiring", {"values": list(spec.wirings)}, list(spec.wirings)]])
    out = Path(out_dir)
    store = StudyStore.open_for_run(out, st)  # type: ignore[arg-type]
    try:
        if store.count("points"):
            raise StudyError(f"the folder {str(out)!r} already holds envelope results; "
                             "results are never overwritten: use a new --out folder, or "
                             "delete the old one", path=spec.path)
        run = store.begin_run("in-process", 1, len(specs))
        store.write_chunk(run, ChunkResult(0, results, "optimize", 0.0), specs)
        store.end_run(run, "finished")
    finally:
        store.close()
    return out


def plot_front(result: dict[str, Any], verification: dict[str, dict] | None = None):
    """Brake force vs achieved margin: every design, the front, the original, the frame."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
    pts: list[ParetoPoint] = result["points"]
    for w in dict.fromkeys(p.wiring for p in pts):
        sel = [p for p in pts if p.wiring == w and p.feasible]
        ax.scatter([-p.max_re for p in sel], [p.F_B_mean / 1e3 for p in sel], s=22,
                   label=f"{w} (lever)")
    fr = [pts[i] for i in result["front"]]
    if fr:
        ax.plot([-p.max_re for p in fr], [p.F_B_mean / 1e3 for p in fr], "k--", lw=1.0,
                label="Pareto front")
    for p in result.get("min_change", []):
        ax.scatter([-p.max_re], [p.F_B_mean / 1e3], marker="D", s=40, facecolors="none",
                   edgecolors="C3", label=f"smallest change {p.wiring}")
    b = result["baseline"]
    ax.scatter([-b.max_re], [b.F_B_mean / 1e3], marker="x", s=60, c="k",
               label="original (lever)")
    ax.axvline(0.0, color="0.5", lw=0.6)
    ax.set_xlabel("stability margin over the envelope, -max Re lambda (1/s)")
    ax.set_ylabel("mean steady brake force (kN)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def _theta_text(theta: dict[str, float]) -> str:
    return (f"k x{theta['stiffness_factor']:.3f}, a x{theta['lever_factor']:.3f}, "
            f"F_cyl {theta['F_cyl']:.0f} N, u {theta['u_src']:.0f} V")


def write_envelope_report(out_dir: str | Path, spec: EnvelopeSpec, result: dict[str, Any],
                          verification: dict[str, dict] | None = None,
                          braking: dict[str, dict] | None = None,
                          active: list[dict] | None = None) -> dict[str, str]:
    """The study report of the store plus ``report/envelope.{md,html}`` and the front PNG."""
    out = Path(out_dir)
    paths = build_report(out)
    doc = ReportDocument(f"Envelope {spec.name}: passive design and active alternatives")
    doc.paragraph(
        f"Lever model grid: {len(spec.speeds_kmh)} speeds {spec.speeds_kmh[0]:g}-"
        f"{spec.speeds_kmh[-1]:g} km/h x mu levels {', '.join(spec.mu_levels)}; frame "
        f"verification adds e_z = {', '.join(f'{e:g}' for e in spec.e_z_mm)} mm. Required "
        f"margin {spec.margin:g} 1/s (max Re lambda <= -margin at every grid point).")
    doc.figure(plot_front(result, verification), "envelope_front",
               "Mean steady brake force against the achieved margin (lever model)")
    base = result["baseline"]
    pts = result["points"]
    rows = [["original", "original", "-", f"{base.F_B_mean:.0f}", "1.000",
             f"{base.max_re:+.2f}", _theta_text(base.theta)]]
    for i in result["front"]:
        p = pts[i]
        rows.append(["front", p.wiring, f"{p.margin:g}", f"{p.F_B_mean:.0f}",
                     f"{p.F_B_mean / base.F_B_mean:.3f}", f"{p.max_re:+.2f}",
                     _theta_text(p.theta)])
    for p in result.get("min_change", []):
        rows.append(["min change", p.wiring, f"{p.margin:g}", f"{p.F_B_mean:.0f}",
                     f"{p.F_B_mean / base.F_B_mean:.3f}", f"{p.max_re:+.2f}",
                     _theta_text(p.theta)])
    doc.table(["design", "wiring", "margin", "F_B N", "F_B rel", "max Re", "variables"],
              rows, caption="Pareto front and smallest changes (lever model)")
    if verification:
        doc.table(["design", "max Re 1/s", "unstable / points", "asym2 max Re",
                   "asym2 unstable", "F_B mean N", "worst at"],
                  [[k, f"{v['max_re']:+.2f}", f"{v['unstable_points']}/{v['n_points']}",
                    f"{v.get('max_re_asym2', float('nan')):+.2f}",
                    f"{v.get('unstable_points_asym2', 0)}/{v['n_points']}",
                    f"{v['F_B_mean']:.0f}",
                    f"{v['worst']['speed_kmh']:.0f} km/h, {v['worst']['mu_level']}, "
                    f"e_z {v['worst']['e_z_mm']:g} mm"] for k, v in verification.items()],
                  caption="Verification on the flexible frame (four-magnet)")
    if braking:
        doc.table(["design", "stop-contact losses A/C", "F_B envelope max N", "onset s"],
                  [[k, f"{v['stop_contact_losses'].get('A', 0)}/"
                       f"{v['stop_contact_losses'].get('C', 0)}",
                    f"{v['envelope_max_N']:.0f}",
                    "-" if v["onset_t"] is None or not math.isfinite(v["onset_t"])
                    else f"{v['onset_t']:.2f}"] for k, v in braking.items()],
                  caption="Frame braking run 43.2 km/h -> 0 (0.1 mm asym2 nudge)")
    if active:
        doc.table(["controller", "unstable / points", "max Re 1/s", "effort"],
                  [[a["controller"], f"{a['unstable_points']}/{a['n_points']}",
                    f"{a['max_re']:+.2f}", f"{a['effort']:.3g} {a['effort_unit']}"]
                   for a in active], caption="Active alternatives over the envelope")
    md, html = doc.write(out / "report", stem="envelope")
    return {"markdown": str(paths.markdown), "html": str(paths.html), "csv": str(paths.csv),
            "envelope_markdown": str(md), "envelope_html": str(html)}


def result_payload(spec: EnvelopeSpec, result: dict[str, Any],
                   verification: dict[str, dict] | None = None,
                   braking: dict[str, dict] | None = None,
                   active: list[dict] | None = None) -> dict[str, Any]:
    """JSON payload of ``mtbctl optimize`` (stable keys, docs/envelope.md)."""
    def pt(p: ParetoPoint) -> dict:
        return asdict(p)

    opt = result["optimum"]
    return {
        "envelope": spec.name, "envelope_hash": spec.hash,
        "grid": {"speeds_kmh": list(spec.speeds_kmh), "mu_levels": list(spec.mu_levels),
                 "e_z_mm": list(spec.e_z_mm)},
        "margin": spec.margin, "baseline": pt(result["baseline"]),
        "points": [pt(p) for p in result["points"]], "front": result["front"],
        "optimum": None if opt is None else pt(result["points"][opt]),
        "min_change": [pt(p) for p in result.get("min_change", [])],
        "verification": verification or {}, "braking": braking or {},
        "active": active or [], "wall_s": result["wall_s"],
    }
