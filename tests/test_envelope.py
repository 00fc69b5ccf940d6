"""Envelope specs, exact design sensitivities and the passive optimiser."""

from __future__ import annotations

import numpy as np
import pytest

from mtbctl.common import resolve_params
from mtbctl.envelope.optimize import EnvelopeProblem, _front, solve_margin, solve_min_change
from mtbctl.envelope.spec import parse_envelope
from mtbctl.study.errors import StudyError
from plant.lever4 import four_magnet_lever_model
from plant.lever4_design import design_of, lever_design_model, soft_abscissa, theta_of
from plant.linearize import linear_matrices
from plant.operating_point import find_steady_state
from plant.symbolic import pack_params

GOOD = """\
[envelope]
name = "t"
speed_kmh = [5.0, 20.0, 60.0]
mu_levels = ["mean", "high"]
e_z_mm = [0.0, 0.47]

[design]
wiring = ["original", "d3"]

[design.lever_factor]
bounds = [0.4, 1.0]

[design.F_cyl]
bounds = [2000.0, 5000.0]
start = 3000.0

[constraints]
margin = 0.5
pareto_margins = [0.0, 2.0]
"""


def _err(text: str) -> StudyError:
    with pytest.raises(StudyError) as info:
        parse_envelope(text, "bad.toml")
    return info.value


def test_good_spec_defaults_and_hash():
    s = parse_envelope(GOOD, "good.toml")
    assert s.speeds_kmh == (5.0, 20.0, 60.0)
    assert s.free == ("lever_factor", "F_cyl")
    assert s.variables["stiffness_factor"].fixed and s.variables["u_src"].lower == 120.0
    assert s.pareto_margins == (0.0, 0.5, 2.0)      # the required margin is added
    assert s.hash == parse_envelope(GOOD + "\n# comment\n").hash
    assert s.hash != parse_envelope(GOOD.replace("margin = 0.5", "margin = 0.6")).hash


@pytest.mark.parametrize("old, new, key, words", [
    ('speed_kmh = [5.0, 20.0, 60.0]', 'speed_kmh = [0.0, 20.0]', "envelope.speed_kmh",
     "outside its allowed range [0.5, 200.0]"),
    ('mu_levels = ["mean", "high"]', 'mu_levels = ["medium"]', "envelope.mu_levels",
     "'medium' is unknown"),
    ('e_z_mm = [0.0, 0.47]', 'e_z_mm = [3.0]', "envelope.e_z_mm", "[0.0, 2.0]"),
    ('bounds = [0.4, 1.0]', 'bounds = [1.0, 0.4]', "design.lever_factor.bounds",
     "lower 1.0 must be below upper 0.4"),
    ('bounds = [0.4, 1.0]', 'bounds = [0.01, 1.0]', "design.lever_factor.bounds",
     "0.01 is outside its allowed range"),
    ('start = 3000.0', 'start = 9000.0', "design.F_cyl.start", "9000.0 is outside"),
    ('wiring = ["original", "d3"]', 'wiring = ["A+B,C"]', "design.wiring", "D"),
    ('margin = 0.5', 'margin = -1.0', "constraints.margin", "-1.0 1/s is outside"),
    ('[constraints]', '[constraints]\nfoo = 1', "constraints.foo", "unknown key"),
])
def test_errors_name_field_value_and_range(old, new, key, words):
    e = _err(GOOD.replace(old, new))
    assert e.key == key and words in str(e) and e.line is not None


def test_value_and_bounds_exclusive():
    e = _err(GOOD.replace('bounds = [0.4, 1.0]', 'bounds = [0.4, 1.0]\nvalue = 0.5'))
    assert "exactly one of value or bounds" in str(e)


@pytest.fixture(scope="module")
def design_point():
    p = resolve_params("thesis-ch5-lever4", ["v_eps=0"], None, 20.0, "high")
    dm = lever_design_model("original", p.friction_law, p.mu_level, p.damping_convention)
    return p, dm


def test_design_model_equals_the_registered_model(design_point):
    p, dm = design_point
    th = theta_of(p, 1.3, 0.6)
    pt = dm.evaluate(pack_params(p), th)
    m = four_magnet_lever_model(p, design_of("x", "original", th))
    op = find_steady_state(m, p)
    A = linear_matrices(m, op).A
    assert np.max(np.abs(op.x - pt.x)) < 1e-12
    assert pt.F_B == pytest.approx(op.outputs["F_B"], rel=1e-12)
    assert np.allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(pt.eigenvalues),
                       rtol=1e-9, atol=1e-9)


def test_exact_gradients_match_finite_differences(design_point):
    p, dm = design_point
    pp = pack_params(p)
    th = theta_of(p, 1.1, 0.8)
    pt = dm.evaluate(pp, th)
    _s0, ds = soft_abscissa(pt.eigenvalues, pt.d_eigenvalues, beta=20.0)
    i = int(np.argmax(pt.eigenvalues.real))
    for k in range(4):
        h = 1e-6 * max(1.0, abs(th[k]))
        e = np.zeros(4)
        e[k] = h
        a, b = dm.evaluate(pp, th + e, pt.x), dm.evaluate(pp, th - e, pt.x)
        assert (a.F_B - b.F_B) / (2 * h) == pytest.approx(pt.dF_B[k], rel=1e-5, abs=1e-6)
        la = a.eigenvalues[np.argmin(abs(a.eigenvalues - pt.eigenvalues[i]))]
        lb = b.eigenvalues[np.argmin(abs(b.eigenvalues - pt.eigenvalues[i]))]
        fd = (la - lb) / (2 * h)
        assert abs(fd - pt.d_eigenvalues[i, k]) <= 1e-5 * max(abs(fd), 1e-3)
        sa = soft_abscissa(a.eigenvalues, beta=20.0)[0]
        sb = soft_abscissa(b.eigenvalues, beta=20.0)[0]
        assert (sa - sb) / (2 * h) == pytest.approx(ds[k], rel=1e-5, abs=1e-8)


def test_soft_abscissa_bounds_the_abscissa():
    lam = np.array([-1 + 3j, -1 - 3j, -0.5, -4.0])
    s, _ = soft_abscissa(lam, beta=10.0)
    assert -0.5 <= s <= -0.5 + np.log(4) / 10.0


def test_problem_gradient_matches_finite_differences():
    spec = parse_envelope(GOOD)
    prob = EnvelopeProblem(spec, "original")
    z = np.array([0.6, 0.4])
    r = prob.evaluate(z)
    for k in range(2):
        e = np.zeros(2)
        e[k] = 1e-6
        a, b = prob.evaluate(z + e), prob.evaluate(z - e)
        assert (a["F_B"] - b["F_B"]) / 2e-6 == pytest.approx(r["dF_B"][k], rel=1e-5)
        assert np.allclose((a["s"] - b["s"]) / 2e-6, r["ds"][:, k], rtol=1e-4, atol=1e-6)


def test_optimiser_meets_margin_and_beats_the_original():
    spec = parse_envelope(GOOD)
    prob = EnvelopeProblem(spec, "original")
    base = prob.evaluate(prob.z_of(prob.theta0))
    assert np.max(base["max_re"]) > 0                      # the original is unstable
    pt = solve_margin(prob, 1.0)
    assert pt.feasible and pt.max_re <= -1.0 + 1e-6
    assert pt.F_B_mean >= base["F_B"]
    assert pt.theta["lever_factor"] < 1.0                  # stops moved (Design 2 family)
    mc = solve_min_change(prob, 0.5, base["F_B"], prob.theta0)
    assert mc is not None and mc.max_re <= -0.5 + 1e-6 and mc.F_B_mean >= base["F_B"] - 1e-6
    # the smallest change is closer to the original than the force-optimal design
    def d(q):
        return sum(((q.theta[k] - prob.theta0[i]) / (prob.upper[j] - prob.lower[j])) ** 2
                          for j, (i, k) in enumerate(zip(prob.idx, prob.free)))
    assert d(mc) <= d(pt) + 1e-9


def test_front_drops_dominated_and_duplicate_points():
    assert _front([(1.0, 1.0), (2.0, 0.5), (0.5, 0.5), (2.0, 0.5), (0.8, 2.0)]) == [1, 0, 4]


SMALL = """\
[envelope]
name = "cli"
speed_kmh = [5.0, 20.0]
mu_levels = ["high"]
e_z_mm = [0.47]

[design]
wiring = ["original"]

[design.lever_factor]
bounds = [0.4, 1.0]

[constraints]
margin = 0.5
pareto_margins = [0.5]

[active]
controllers = ["lqr-pressure"]
"""


def test_cli_optimize_json_store_report_and_refusal(tmp_path):
    import json
    import sqlite3

    from typer.testing import CliRunner

    from mtbctl.cli import app

    f = tmp_path / "env.toml"
    f.write_text(SMALL)
    out = tmp_path / "out"
    runner = CliRunner()
    res = runner.invoke(app, ["optimize", str(f), "--out", str(out), "--no-verify",
                              "--json", "--quiet", "--plot", str(tmp_path / "front.png")])
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert {"baseline", "points", "front", "optimum", "min_change", "active",
            "verification", "report", "envelope_hash"} <= set(d)
    assert d["baseline"]["max_re"] > 0 and d["optimum"]["max_re"] <= -0.5 + 1e-6
    assert d["optimum"]["F_B_mean"] >= d["baseline"]["F_B_mean"]
    assert d["active"][0]["controller"] == "lqr-pressure"
    assert (tmp_path / "front.png").stat().st_size > 0
    # the store is one file: no -wal / -shm journal files left next to it
    assert sorted(p.name for p in out.iterdir() if p.name.startswith("study.sqlite")) == [
        "study.sqlite"]
    rows = sqlite3.connect(out / "study.sqlite").execute(
        "SELECT json_extract(axes, '$.kind'), json_extract(scalars, '$.\"opt.max_re\"') "
        "FROM points ORDER BY point_id").fetchall()
    assert rows[0][0] == "original" and rows[0][1] == pytest.approx(d["baseline"]["max_re"])
    assert (out / "report" / "envelope.md").exists() and (out / "report" / "report.html").exists()
    again = runner.invoke(app, ["optimize", str(f), "--out", str(out), "--no-verify"])
    assert again.exit_code == 2 and "already holds results" in again.output


def test_cli_optimize_bad_spec_exit_2(tmp_path):
    from typer.testing import CliRunner

    from mtbctl.cli import app

    f = tmp_path / "env.toml"
    f.write_text(SMALL.replace("bounds = [0.4, 1.0]", "bounds = [0.4, 9.0]"))
    res = CliRunner().invoke(app, ["optimize", str(f), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2
    assert "design.lever_factor.bounds" in res.output and "[0.05, 2.0]" in res.output


@pytest.mark.slow
def test_frame_verification_separates_original_and_moved_stops():
    from mtbctl.envelope.optimize import verify_on_frame

    spec = parse_envelope(SMALL.replace('speed_kmh = [5.0, 20.0]', 'speed_kmh = [20.0]')
                          .replace('mu_levels = ["high"]', 'mu_levels = ["mean"]'))
    th = {"stiffness_factor": 1.0, "lever_factor": 1.0, "F_cyl": 3000.0, "u_src": 120.0}
    orig = verify_on_frame(spec, th, "original")
    moved = verify_on_frame(spec, {**th, "lever_factor": 0.5}, "original")
    assert orig["max_re"] > 0 and orig["unstable_points"] == 1     # asym2 at 20 km/h
    assert moved["max_re"] < 0 and moved["unstable_points"] == 0   # Design 2 family
    assert moved["F_B_mean"] > orig["F_B_mean"]
    assert orig["max_re_asym2"] > 0          # the unstable mode is the 28 Hz asym2
    # moved stops: every mode stable (asym2 may not be labelled, then NaN)
    assert not moved["max_re_asym2"] > 0


@pytest.mark.slow
def test_every_active_alternative_on_the_lever_envelope():
    """Each [active] controller kind (fixed, scheduled, multi-model, H-inf, MPC) is scored
    on the spec's grid; the grid-designed ones meet the margin where the fixed LQR fails."""
    from mtbctl.envelope.active import active_alternatives

    names = ["lqr-pressure", "scheduled-pressure", "robust-pressure", "hinf-pressure",
             "mpc-pressure"]
    text = GOOD.replace('pareto_margins = [0.0, 2.0]\n', 'pareto_margins = [0.0, 2.0]\n\n'
                        f'[active]\ncontrollers = {names!r}\n'.replace("'", '"'))
    spec = parse_envelope(text)
    rows = {r["controller"]: r for r in active_alternatives(spec)}
    assert list(rows) == names
    for r in rows.values():
        assert r["n_points"] == len(spec.speeds_kmh) * len(spec.mu_levels)
        assert len(r["max_re_points"]) == r["n_points"]
        assert r["max_re"] == pytest.approx(max(r["max_re_points"]))
        assert np.isfinite(r["effort"]) and r["effort"] > 0
    # on this grid the fixed LQR (-0.46 1/s) misses the 0.5 1/s margin; the two designs
    # made on the grid meet it
    assert not rows["lqr-pressure"]["meets_margin"]
    for name in ("robust-pressure", "hinf-pressure"):
        assert rows[name]["meets_margin"] and rows[name]["max_re"] <= -spec.margin
