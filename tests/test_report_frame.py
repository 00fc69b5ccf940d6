"""Report section ``frame`` (mtbctl/report/frame.py) at low resolution.

Reference numbers: plant/frame/NOTES.md (phase 2) and thesis Fig. 5.3, Figs. 6.3-6.9,
Table 5.2.
"""

from __future__ import annotations

import numpy as np
import pytest

from mtbctl.report.frame import crossings, frame_designs, speed_grid
from mtbctl.report.registry import ReportContext, load_sections


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("frame_report")
    return out, frame_designs(ReportContext(out=out, resolution=0.4))


def _verdict(res, start: str) -> str:
    return next(c.verdict for c in res.comparisons if c.quantity.startswith(start))


def test_registered():
    assert "frame" in {s.key for s in load_sections()}


def test_speed_grid_keeps_force_and_peak_speeds():
    g = speed_grid(0.1)
    assert len(g) >= 7 and {20.0, 12.0, 10.0, 72.0, 3.0} <= set(g.tolist())
    assert np.all(np.diff(g) < 0)
    assert len(speed_grid(1.0)) == 14


def test_crossings_interpolates():
    s = np.array([70.0, 60.0, 10.0, 0.0])
    assert crossings(s, np.array([-1.0, 1.0, 1.0, -1.0])) == pytest.approx([65.0, 5.0])


@pytest.mark.slow
def test_files_written(result):
    out, _ = result
    assert (out / "frame_re_vs_speed.png").stat().st_size > 10_000
    head = (out / "frame_designs.csv").read_text().splitlines()[0]
    assert "re_asym2_original" in head and "F_B_d2" in head
    assert "mu_G" in (out / "frame_contacts.csv").read_text()
    assert (out / "frame_stop_forces.png").stat().st_size > 10_000


@pytest.mark.slow
def test_verdicts(result):
    _, res = result
    # D2 stable everywhere with more brake force (Figs. 6.3-6.5; NOTES: max Re -0.29 1/s,
    # F_B +6 % / +19 % at 20 / 10 km/h)
    assert _verdict(res, "frame D2") == "reproduced"
    # D3: asym2 stable, symmetric mode unchanged (exact structural oracle, Fig. 6.9)
    assert _verdict(res, "frame D3") == "reproduced"
    # the thesis' 8 / 28 Hz belong to the shaker case (magnets off): 2.57 / 23.2 Hz here,
    # and no physical rod section gives both (docs/frame.md)
    assert _verdict(res, "frame: asymmetric modes in the thesis' shaker").startswith(
        "NOT reproduced")
    c = next(c for c in res.comparisons if c.quantity.startswith("frame: asymmetric modes"))
    assert c.model.startswith("2.57 / 23.2;")
    # the symmetric mode stays stable (thesis: unstable below 35 km/h)
    assert _verdict(res, "frame: sym1 unstable").startswith("NOT reproduced")
    # contacts 6 -> 5 -> 4 with the first opening in the thesis' 0.16-0.22 zone (Table 5.2)
    assert _verdict(res, "frame: closed contacts").startswith("reproduced")
    # D1 moves the onset down; whether its window also ends higher than the original's
    # depends on the contact branch at low speed (docs/frame.md), so both verdicts occur
    assert _verdict(res, "frame D1").startswith(("reproduced", "partly"))
    # nonlinear run at 20 km/h: the original's stop forces vibrate left against right
    # (Fig. 5.6; NOTES: correlation -0.57 in the braking run), D2 stays quiet (Fig. 6.10);
    # the 0.8 s run of resolution 0.4 ends before the first stop-contact loss
    assert _verdict(res, "frame, nonlinear") in (
        "reproduced", "partly (vibration grows, no stop-contact loss yet in this short run)")


@pytest.mark.slow
def test_asym2_window_numbers(result):
    _, res = result
    c = next(c for c in res.comparisons if c.quantity.startswith("frame: 28 Hz"))
    lo, hi = (float(x) for x in c.model.split(",")[0].split("-"))
    assert hi == pytest.approx(65.0, abs=3.0)  # NOTES: onset ≈ 65 km/h (thesis 70)
    assert lo == pytest.approx(6.6, abs=1.0)   # NOTES: ≈ 6.6 km/h (thesis 10)
    # rigid magnets: peak between the inward-endpiece lift-off (≈ 15 km/h) and 20 km/h,
    # the contact branch decides (docs/frame.md; thesis ≈ 20)
    peak = float(c.model.split("peak at ")[1].split()[0])
    assert 12.0 <= peak <= 22.0
    assert not c.verdict.startswith("NOT")
