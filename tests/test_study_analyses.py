"""Study analyses against the chapter-4 numbers (thesis 4.1-4.2, read as in docs/model_notes.md)."""

from __future__ import annotations

import numpy as np
import pytest

from mtbctl.study.analyses import ANALYSES, PointContext, label_modes, register_analysis
from mtbctl.study.spec import parse_study
from mtbctl.study.worker import run_chunk
from plant.params import BrakeParams


def _eig(model: str, **params) -> dict:
    ctx = PointContext(0, model, "original", BrakeParams(**params))
    return ANALYSES["eig"].func(ctx, ANALYSES["eig"].options)


def test_single_magnet_at_crot_1_is_oscillatory_unstable():
    # Thesis 4.1 / docs/model_notes.md: one real eigenvalue near -45 1/s, a complex pair with small
    # positive real part near 26 Hz.
    out = _eig("single", C_rot=1.0)
    assert out["eig.label"] == ["oscillatory", "real"]
    assert 0.0 < out["eig.mode.oscillatory.re"] < 3.0
    assert out["eig.mode.oscillatory.freq_hz"] == pytest.approx(26.0, abs=1.5)
    assert out["eig.re"][1] == pytest.approx(-45.0, abs=3.0)
    assert out["eig.stable"] == 0.0


def test_stability_boundaries_over_crot():
    # (4.17) changes sign at C_rot ~ 1.57 in the canonical reading (thesis: 1.64);
    # the series double model's asymmetric mode needs C_rot > ~2.4 (thesis: 2.38).
    assert _eig("single", C_rot=1.50)["eig.max_re"] > 0 > _eig("single", C_rot=1.65)["eig.max_re"]
    lo, hi = _eig("double-series", C_rot=2.3), _eig("double-series", C_rot=2.5)
    assert lo["eig.mode.asymmetric.re"] > 0 > hi["eig.mode.asymmetric.re"]


def test_symmetric_mode_equal_in_series_parallel_and_single():
    # Thesis 4.2: the symmetric mode is the same for both wirings (and, with
    # 2 c_x b^2 = c_rot, equal to the single magnet's mode).
    s, p, one = (_eig(m, C_rot=1.3) for m in ("double-series", "double-parallel", "single"))
    assert s["eig.mode.symmetric.re"] == pytest.approx(p["eig.mode.symmetric.re"], rel=1e-9)
    assert s["eig.mode.symmetric.re"] == pytest.approx(one["eig.mode.oscillatory.re"], rel=1e-9)
    assert p["eig.mode.asymmetric.re"] == pytest.approx(p["eig.mode.symmetric.re"], rel=1e-9)
    assert s["eig.mode.asymmetric.re"] > s["eig.mode.symmetric.re"] + 1.0   # series amplifies


def test_labelled_eigenvalues_are_those_of_A():
    ctx = PointContext(0, "double-series", "original", BrakeParams(C_rot=1.7))
    A = ctx.matrices.A
    vals, labels = label_modes(ctx.model, A)
    np.testing.assert_allclose(np.sort_complex(vals), np.sort_complex(np.linalg.eigvals(A)),
                               rtol=1e-9)
    assert sorted(labels) == ["asymmetric", "asymmetric", "real", "real", "symmetric", "symmetric"]


def test_steady_state_outputs():
    ctx = PointContext(0, "single", "original", BrakeParams())
    out = ANALYSES["steady_state"].func(ctx, ANALYSES["steady_state"].options)
    # F_B = mu F_N at the steady state (linear law, mu = 0.3, no lateral friction)
    assert out["steady_state.F_B"] == pytest.approx(0.3 * out["steady_state.F_N"], rel=1e-12)
    assert out["steady_state.i"] == pytest.approx(100.0 / 10.0)    # u / R_el
    assert not any(k.startswith("steady_state.P_") for k in out)


def test_failed_point_is_recorded_not_raised():
    # A point whose analysis finds no steady state is stored as "failed" with the reason;
    # the other points of the chunk and the other analyses are computed.
    from plant.errors import SteadyStateError

    def picky(ctx, options):
        if ctx.params.C_rot > 1.5:
            raise SteadyStateError("fold of the branch (test)")
        return {"picky.ok": 1.0}

    register_analysis("picky", picky, "fails above C_rot = 1.5")
    try:
        text = """
[study]
name = "f"
models = ["single"]
analyses = ["eig", "picky"]
[grid]
C_rot = [1.0, 2.0]
"""
        pts = parse_study(text).points()
        res = run_chunk((0, pts, ("eig", "picky"), {"eig": {}, "picky": {}}))
    finally:
        ANALYSES.pop("picky")
    ok, bad = res.points
    assert ok.status == "ok" and ok.scalars["picky.ok"] == 1.0 and "eig.max_re" in ok.scalars
    assert bad.status == "failed" and "picky: SteadyStateError: fold" in bad.error
    assert bad.scalars == {} and bad.arrays == {}


def test_batch_hook_is_used_for_whole_chunks():
    calls = []

    def batch(contexts, options):
        calls.append(len(contexts))
        return [{"probe.C_rot": c.params.C_rot} for c in contexts]

    register_analysis("probe", lambda ctx, o: {}, "test probe", batch=batch)
    try:
        text = """
[study]
name = "b"
models = ["single"]
analyses = ["probe"]
[grid]
C_rot = [1.0, 2.0, 3.0]
"""
        pts = parse_study(text).points()
        res = run_chunk((0, pts, ("probe",), {"probe": {}}))
        assert calls == [3]
        assert [p.scalars["probe.C_rot"] for p in res.points] == [1.0, 2.0, 3.0]
    finally:
        ANALYSES.pop("probe")


def test_vectorised_prefill_matches_point_wise_solver():
    # plant.batch (unrolled Newton, mapped casadi call) against find_steady_state per point
    from mtbctl.study.analyses import prefill_steady_states

    text = """
[study]
name = "v"
preset = "thesis-ch5"
models = ["single", "double-series"]
analyses = ["eig", "steady_state"]
[grid]
C_rot = [0.5, 1.0, 2.0, 3.0]
speed_kmh = [3.0, 20.0, 60.0]
"""
    pts = parse_study(text).points()

    def ctxs():
        return [PointContext(p.point_id, p.model, p.design, BrakeParams(**p.params))
                for p in pts]

    fast, slow = ctxs(), ctxs()
    assert prefill_steady_states(fast) == len(pts)
    for f, s in zip(fast, slow):
        np.testing.assert_allclose(f.operating_point.x, s.operating_point.x, rtol=1e-10,
                                   atol=1e-14)
        np.testing.assert_allclose(f.A, s.matrices.A, rtol=1e-8, atol=1e-8)
        for name, value in s.operating_point.outputs.items():
            assert f.operating_point.outputs[name] == pytest.approx(value, rel=1e-9, abs=1e-9)


def test_eig_batch_equals_point_wise():
    # the vectorised labelling (plant.eigen.label_eigenvalues_batch) gives the point path's
    # outputs: same keys, same labels, same numbers
    text = """
[study]
name = "v"
preset = "thesis-ch5"
models = ["single", "double-series", "double-parallel"]
analyses = ["eig"]
[grid]
C_rot = [0.5, 1.0, 2.0, 3.0]
speed_kmh = [3.0, 20.0, 60.0]
"""
    eig = ANALYSES["eig"]
    ctx = [PointContext(p.point_id, p.model, p.design, BrakeParams(**p.params))
           for p in parse_study(text).points()]
    batch = eig.batch(ctx, eig.options)
    for c, b in zip(ctx, batch):
        point = eig.func(c, eig.options)
        assert point.keys() == b.keys()
        assert point["eig.label"] == b["eig.label"]
        for k, v in point.items():
            if k != "eig.label":
                np.testing.assert_allclose(b[k], v, rtol=1e-12, atol=1e-12)


def test_four_magnet_designs_structural_facts():
    # docs/model_notes.md: Design 3 makes the 2nd asymmetric mode equal to all-parallel wiring
    # and leaves the symmetric modes unchanged; the original series wiring amplifies it.
    text = """
[study]
name = "d"
preset = "thesis-ch5-lever4"
models = ["four-magnet-lever"]
designs = ["original", "d3", "parallel"]
analyses = ["eig"]
[grid]
speed_kmh = [10.0, 20.0, 40.0]
"""
    pts = parse_study(text).points()
    ctx = [PointContext(p.point_id, p.model, p.design, BrakeParams(**p.params)) for p in pts]
    eig = ANALYSES["eig"]
    out = eig.batch(ctx, eig.options)
    by = {(c.design, c.params.v): o for c, o in zip(ctx, out)}
    for v in {c.params.v for c in ctx}:
        orig, d3, par = by[("original", v)], by[("d3", v)], by[("parallel", v)]
        assert d3["eig.mode.asym2.re"] == pytest.approx(par["eig.mode.asym2.re"], rel=1e-9)
        assert d3["eig.mode.sym1.re"] == pytest.approx(orig["eig.mode.sym1.re"], rel=1e-9)
        assert orig["eig.mode.asym2.re"] > d3["eig.mode.asym2.re"]
