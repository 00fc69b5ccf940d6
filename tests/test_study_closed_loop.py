"""Closed-loop eigen analysis of studies (mtbctl/study/closed_loop.py): equals the
harness' linear closed-loop analysis, passive = open loop, fixed gains off design."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.catalogue import design_controller
from controllers.closed_loop import closed_loop_max_re
from controllers.scenarios import scenario_by_name
from mtbctl.study.closed_loop import closed_loop_point
from mtbctl.study.errors import StudyError
from mtbctl.study.executors import SerialExecutor
from mtbctl.study.runner import run_study
from mtbctl.study.spec import parse_study
from mtbctl.study.store import StudyStore
from plant.presets import preset

TEXT = """\
[study]
name = "cl"
preset = "thesis-ch4"
models = ["single"]
controllers = ["passive", "lqr-voltage"]
analyses = ["closed_loop_eig"]

[options.closed_loop_eig]
design_v_kmh = 20.0

[params]
friction_law = "fit"
v_eps = 0.05

[grid]
speed_kmh = [10.0, 20.0, 40.0]
"""


@pytest.fixture(scope="module")
def points(tmp_path_factory):
    out = tmp_path_factory.mktemp("cl")
    run_study(parse_study(TEXT), out, SerialExecutor(), progress=False)
    with StudyStore.open_existing(out) as store:
        return store.points()


def test_passive_is_open_loop_and_unstable(points):
    passive = [p for p in points if p["controller"] == "passive"]
    assert [p["status"] for p in passive] == ["ok"] * 3
    for p in passive:
        s = p["scalars"]
        # passive: the closed loop IS the actuated plant (log of the ZOH map)
        assert s["closed_loop.max_re"] == pytest.approx(s["closed_loop.open_loop_max_re"],
                                                        abs=1e-6)
    # the Table 4.1 magnet with the mean fit vibrates at 20 km/h (critical 24.6 km/h)
    at20 = next(p for p in passive if p["axes"]["speed_kmh"] == 20.0)
    assert at20["scalars"]["closed_loop.stable"] == 0.0


def test_fixed_gain_lqr_equals_harness_speed_sweep(points):
    """design_v_kmh = 20: one design at 20 km/h on mean mu, evaluated at each speed,
    is exactly the harness' closed_loop_max_re of the same controller."""
    ctrl, _, model = design_controller("lqr-voltage", "single",
                                       preset("thesis-ch4").replace(
                                           friction_law="fit", v_eps=0.05),
                                       scenario_by_name("const20"))
    ref = closed_loop_max_re(ctrl, model, preset("thesis-ch4").replace(
        friction_law="fit", v_eps=0.05), v_kmh=(10.0, 20.0, 40.0))
    ctl = sorted((p for p in points if p["controller"] == "lqr-voltage"),
                 key=lambda p: p["axes"]["speed_kmh"])
    got = [p["scalars"]["closed_loop.max_re"] for p in ctl]
    np.testing.assert_allclose(got, ref["max_re"], rtol=1e-6, atol=1e-6)
    assert all(p["scalars"]["closed_loop.stable"] == 1.0 for p in ctl)


def test_design_at_point_differs_from_fixed_design():
    p = preset("thesis-ch4").replace(friction_law="fit", v_eps=0.05,
                                                      v=40 / 3.6)
    at_point, ol = closed_loop_point("lqr-voltage", "single", "original", p)
    fixed, ol2 = closed_loop_point("lqr-voltage", "single", "original", p, design_v_kmh=20.0)
    np.testing.assert_allclose(np.sort_complex(ol), np.sort_complex(ol2))
    assert at_point.real.max() < 0 and fixed.real.max() < 0
    assert abs(at_point.real.max() - fixed.real.max()) > 1e-3


def test_bad_options_and_controllers():
    with pytest.raises(StudyError) as err:
        parse_study(TEXT.replace("design_v_kmh = 20.0", 'design_v_kmh = "fast"'))
    assert "design_v_kmh" in err.value.key
    with pytest.raises(StudyError):
        parse_study(TEXT.replace('"lqr-voltage"]', '"lqr-warp"]'))
