"""The four-magnet lever report section (mtbctl demo --section lever4) and its helper."""

from __future__ import annotations

import numpy as np

from mtbctl.report.lever4 import lever4_designs
from mtbctl.report.registry import ReportContext
from plant.pattern_map import unstable_bands


def test_unstable_bands_interpolates_the_edges():
    v = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    re = np.array([-1.0, 1.0, 1.0, -1.0, -1.0, 3.0])
    assert unstable_bands(v, re) == [(0.5, 2.5), (4.2, 5.0)]
    assert unstable_bands(v[::-1], re[::-1]) == [(0.5, 2.5), (4.2, 5.0)]
    assert unstable_bands(v, -np.abs(re)) == []


def test_lever4_section_writes_files_and_keeps_the_structural_findings(tmp_path):
    res = lever4_designs(ReportContext(out=tmp_path, resolution=0.2))
    assert all(p.stat().st_size > 1000 for p in res.figures)
    assert res.files[0].read_text().startswith("speed_kmh,re_original_asym1")
    verdicts = {c.quantity: c.verdict for c in res.comparisons}
    # exact structural properties and the calibrated low-speed recovery (docs/model_notes.md)
    assert verdicts["D3: symmetric modes unchanged"] == "reproduced"
    assert verdicts["D2: largest Re(lambda) of all modes (1/s)"] == "reproduced"
    # a model check (no thesis number), in the model-check table
    assert verdicts["kappa = 0: asym2 rises monotonically as speed falls"] == "as expected"
    assert verdicts["asym2 stable again below (km/h)"].startswith("reproduced")
