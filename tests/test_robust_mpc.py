"""Multi-model robust state feedback and the constrained pressure MPC."""

from __future__ import annotations

import numpy as np
import pytest

from controllers.catalogue import default_params, design_controller
from controllers.mpc import design_mpc
from controllers.robust import (
    design_multimodel,
    envelope_abscissa,
    envelope_plants,
    linear_effort,
)
from plant.simulate import Simulator


@pytest.fixture(scope="module")
def double_grid():
    p = default_params("double-series")
    c, lp, model = design_controller("lqr-both", "double-series", p, "brake-mean")
    grid = envelope_plants(model, p, (3, 5, 10, 20, 40), ("high", "mean"))
    return c, lp, model, grid


def test_robust_feedback_stabilises_grid_where_fixed_lqr_fails(double_grid):
    c, _, _, grid = double_grid
    fixed = envelope_abscissa(c.K, grid, c.controlled, 1e-3)
    assert np.any(fixed > 0)                       # the fixed-gain LQR fails at low speed
    r = design_multimodel(c, grid, margin=0.2)
    robust = envelope_abscissa(r.K, grid, r.controlled, 1e-3)
    assert np.all(robust <= -0.2)
    assert r.design_info["met"] and r.design_info["max_re_grid"] == pytest.approx(
        robust.max())
    # same structure as the nominal: operating point and inputs are kept
    assert r.controlled == c.controlled and np.array_equal(r.x_op, c.x_op)


def test_robust_gradient_matches_finite_differences(double_grid):
    c, _, _, grid = double_grid
    from controllers.robust import _abscissa

    g = grid[0]
    K = np.asarray(c.K, float)
    re, z, W, V = _abscissa(K, g, c.controlled, 1e-3, left=True)
    j = int(np.argmax(re))
    w, v = W[:, j], V[:, j]
    dz = -np.outer(g.Bd[:, list(c.controlled)].T @ w.conj(), v) / np.vdot(w, v)
    grad = (dz / z[j]).real / 1e-3
    rng = np.random.default_rng(0)
    D = rng.standard_normal(K.shape) * (np.abs(K) + 1e-9 * np.abs(K).max()) * 1e-6
    rp = _abscissa(K + D, g, c.controlled, 1e-3)[0]
    rm = _abscissa(K - D, g, c.controlled, 1e-3)[0]
    fd = (rp[np.argmin(abs(rp - re[j]))] - rm[np.argmin(abs(rm - re[j]))]) / 2
    assert fd == pytest.approx(float(np.sum(grad * D)), rel=1e-4, abs=1e-9)


def test_linear_effort_counts_diverging_points(double_grid):
    c, lp, _, grid = double_grid
    x0 = np.zeros(lp.sys.A.shape[0])
    x0[lp.state_names.index("alpha_A")] = 1e-3
    x0[lp.state_names.index("alpha_B")] = -1e-3
    e = linear_effort(c.K, grid, c.controlled, 1e-3, x0, t_end=4.0)
    assert e["diverged"] >= 1 and e["max"] > 0


@pytest.fixture(scope="module")
def lever_plant():
    p = default_params("four-magnet-lever")
    c, lp, model = design_controller("lqr-pressure", "four-magnet-lever", p, "const20")
    return c, lp, model, p


def test_mpc_without_blocking_equals_lqr(lever_plant):
    c, lp, _, _ = lever_plant
    mpc = design_mpc(lp, sample_time=1e-3, horizon=20, block=1)
    assert np.allclose(mpc.K, c.K, rtol=1e-6, atol=1e-9 * np.abs(c.K).max())
    dx = np.zeros(len(lp.state_names))
    dx[lp.state_names.index("alpha_A")] = 1e-7          # tiny: no constraint active
    assert np.allclose(mpc.first_move(dx), -c.K @ dx, rtol=1e-3,
                       atol=1e-3 * np.abs(c.K @ dx).max())


def test_mpc_respects_rate_and_range(lever_plant):
    _, lp, model, _p = lever_plant
    mpc = design_mpc(lp, sample_time=1e-3, horizon=30, block=5)
    band, p_max = mpc.design_info["rate_band_Pa"], mpc.design_info["p_max_Pa"]
    x0 = lp.op.x.copy()
    for m, s in zip("ABCD", (1, 1, -1, -1), strict=True):   # 20 mrad asym2 deflection
        x0[lp.state_names.index(f"alpha_{m}")] += s * 2e-2
    sim = Simulator(model, lp.params, inputs=dict(zip(model.input_names, lp.op.u,
                                                       strict=True)))
    res = sim.run(0.3, x0, dt_out=1e-3, controller=mpc)
    ip = [model.input_names.index(f"p_cmd_{m}") for m in "ABCD"]
    ic = [model.state_names.index(f"p_cyl_{m}") for m in "ABCD"]
    P, C = res.u[:, ip], res.x[:, ic]
    tol = 1e-3 * band
    assert P.min() >= -tol and P.max() <= p_max + tol           # range
    assert np.abs(P - C).max() <= band + 0.02 * band               # the valve never clips
    assert np.abs(P - C).max() >= 0.5 * band                       # and the limit is used
    t = mpc.timing()
    assert t["n"] >= 290 and set(mpc.status_counts) <= {"solved", "solved inaccurate"}


def test_mpc_export_round_trip(lever_plant, tmp_path):
    from controllers.export import export_json, load_json

    _, lp, _, _ = lever_plant
    mpc = design_mpc(lp, sample_time=1e-3, horizon=20, block=5)
    back = load_json(export_json(mpc, tmp_path / "mpc.json"))
    dx = np.zeros(len(lp.state_names))
    dx[lp.state_names.index("alpha_A")] = 5e-3                # large: constraints active
    assert np.allclose(back.first_move(dx), mpc.first_move(dx), rtol=1e-6, atol=1e-3)
    assert back.K.shape == mpc.K.shape and back.sample_time == mpc.sample_time


def test_mpc_tolerance_is_checked_exported_and_changes_little(lever_plant, tmp_path):
    from controllers.errors import DesignError
    from controllers.export import export_json, load_json

    _, lp, _, _ = lever_plant
    for bad in (0.0, -1e-3, 0.5):
        with pytest.raises(DesignError, match="tolerance"):
            design_mpc(lp, sample_time=1e-3, horizon=20, block=5, tolerance=bad)
    for bad in (0.0, -1e-4, 2.0):
        with pytest.raises(DesignError, match="time_limit"):
            design_mpc(lp, sample_time=1e-3, horizon=20, block=5, time_limit=bad)
    fine = design_mpc(lp, sample_time=1e-3, horizon=20, block=5)
    coarse = design_mpc(lp, sample_time=1e-3, horizon=20, block=5, tolerance=1e-3,
                        time_limit=7e-4)
    back = load_json(export_json(coarse, tmp_path / "mpc.json"))
    assert back.tolerance == coarse.tolerance == 1e-3 and fine.tolerance == 1e-5
    assert back.time_limit == coarse.time_limit == 7e-4 and fine.time_limit is None
    dx = np.zeros(len(lp.state_names))
    dx[lp.state_names.index("alpha_A")] = 5e-3
    a, b = fine.first_move(dx), coarse.first_move(dx)
    assert np.all(np.isfinite(b)) and np.abs(a - b).max() <= 0.05 * np.abs(a).max() + 1e-3
