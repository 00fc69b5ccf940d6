"""Tests of the four-magnet frame model (plant/frame/model.py) and its analyses (steady.py,
linear_modes.py, sweeps.py, stability_map.py under plant/frame/; thesis ch. 5-6).

Each physics assertion cites the thesis result it checks and the numbers this model gives
(plant/frame/NOTES.md). Models are built once per module (casadi build + compile ~1 s).
"""

from __future__ import annotations

import numpy as np
import pytest

from plant.designs import Design, load_designs, parse_grouping
from plant.errors import ModelError, ParameterError
from plant.frame.geometry import CONTACT_POINTS
from plant.frame.linear_modes import frame_modes, mode_by_label
from plant.frame.model import frame_model
from plant.frame.stability_map import stability_map
from plant.frame.steady import contacts, frame_steady_state
from plant.frame.sweeps import contact_sweep
from plant.linearize import linearize, linearize_at
from plant.models import get_model
from plant.presets import preset

P = preset("thesis-ch5-frame")
KMH = 1 / 3.6


@pytest.fixture(scope="module")
def models():
    return {d: frame_model(d, P) for d in ("original", "d1", "d2", "d3", "parallel")}


_OPS: dict = {}
#: Speed ladder (km/h) of the continuation behind :func:`op_at`, as in a braking run.
_LADDER = (80, 72, 65, 60, 55, 50, 45, 40, 35, 30, 25, 20, 15, 12, 10, 8, 7, 6, 5, 4, 3, 2)


def op_at(models, design: str, v_kmh: float, **changes):
    """Cached steady state, continued down the fixed speed ladder from 80 km/h.

    The branch (contact pattern) can depend on the start (snap-through folds); a fixed
    path makes every test see the same state whatever order the tests run in.
    """
    key = (design, v_kmh, tuple(sorted(changes.items())))
    if key not in _OPS:
        above = [v for v in _LADDER if v > v_kmh]
        x0 = op_at(models, design, above[-1], **changes).x if above else None
        _OPS[key] = frame_steady_state(models[design], P.replace(v=v_kmh * KMH, **changes),
                                       x0=x0)
    return _OPS[key]


def re_of(models, design, v_kmh, label, **changes):
    op = op_at(models, design, v_kmh, **changes)
    m = mode_by_label(frame_modes(models[design], op), label)
    assert m is not None, f"no {label} mode for {design} at {v_kmh} km/h"
    return m


# --- structure, registry, pipeline -----------------------------------------------------
def test_registry_and_pipeline(models):
    m = get_model("four-magnet", P, "d3")
    assert m is models["d3"]
    assert m.n_states == 2 * m.info.n_q + 8
    assert m.state_names[-8:] == tuple(f"phi_{j}{k}" for j in "ABCD" for k in "12")
    op = op_at(models, "original", 20)
    ss = linearize(models["original"], op, outputs=["F_B_A", "F_B_C", "i_AD", "i_BC"])
    assert ss.nstates == m.n_states
    assert list(ss.output_labels) == ["F_B_A", "F_B_C", "i_AD", "i_BC"]
    # the core pipeline (find_steady_state / linearize_at) delegates to the frame solver
    op2, ss2 = linearize_at(models["original"], P.replace(v=20 * KMH))
    assert np.allclose(op2.x, op.x, rtol=1e-6, atol=1e-9)
    assert ss2.nstates == m.n_states


def test_steady_state_force_and_power_balance(models):
    op = op_at(models, "original", 20)
    o = op.outputs
    # x: all friction goes through the two stops (frame at rest)
    assert o["F_B"] == pytest.approx(o["F_R"], rel=1e-8)
    assert o["F_B_A"] == pytest.approx(o["F_B_C"], rel=1e-6)  # left/right symmetric
    # z: contact normal forces carry attraction, cylinders (Table 5.1: 3000 N) and weight
    F_Az = sum(o[f"F_Az_{j}{k}"] for j in "ABCD" for k in "12")
    mass = _frame_mass(models["original"])
    assert o["F_N_total"] == pytest.approx(F_Az + 4 * P.F_cyl + mass * P.g, rel=1e-8)
    # electrical steady state: source power = resistor losses; each loop carries u/R_el
    assert o["P_el_src"] + o["P_el_R"] == pytest.approx(0.0, abs=1e-6 * o["P_el_src"])
    assert o["i_AD"] == pytest.approx(P.u_src / P.R_el, rel=1e-9)
    # friction power = brake-force power at rest
    assert -o["P_mech_R"] == pytest.approx(o["P_mech_B"], rel=1e-8)


def _frame_mass(model):
    from plant.frame.assembly import assemble_frame

    fp = model.info.frame_preset
    return assemble_frame(fp.geometry, fp.sections).total_mass


# --- Fig. 5.1 / Table 5.2: contact status ---------------------------------------------
@pytest.fixture(scope="module")
def contact_rows():
    m = frame_model("original", P.replace(friction_law="linear"))
    return contact_sweep(m, P.replace(friction_law="linear"), [0.08, 0.14, 0.20, 0.26, 0.32],
                         [0.0, 0.47e-3, 0.8e-3])


def _row(rows, mu, ez):
    return next(r for r in rows if abs(r["mu_G"] - mu) < 1e-9 and abs(r["e_z"] - ez) < 1e-12)


def test_contact_status_vs_mu_and_ez(contact_rows):
    # Thesis Fig. 5.1/Table 5.2, e_z = 0.47 mm: six contacts per side at small mu, inward
    # endpieces open in the transition mu = 0.16-0.22 (here A2 opens at 0.14-0.20,
    # B2 near 0.26), four at the top.
    assert _row(contact_rows, 0.08, 0.47e-3)["n_closed_left"] == 6
    hi = _row(contact_rows, 0.32, 0.47e-3)
    assert "A2" not in hi["closed"] and hi["n_closed_left"] <= 5
    assert set(hi["closed"]) >= {"A1", "AZG", "B1", "BZG"}
    # e_z = 0.8 mm: four contacts per side, one endpiece per magnet plus jZG (Table 5.2
    # orange: j1 and jZG). At mu = 0.08 this model rests on j2 + jZG (tilt bistability,
    # plant/frame/NOTES.md); from mu = 0.20 on it is j1 + jZG as in the thesis.
    assert _row(contact_rows, 0.08, 0.8e-3)["n_closed_left"] == 4
    assert {"AZG", "BZG"} <= set(_row(contact_rows, 0.08, 0.8e-3)["closed"])
    assert set(c for c in _row(contact_rows, 0.26, 0.8e-3)["closed"] if c[0] in "AB") == {
        "A1", "AZG", "B1", "BZG"}
    # no welding: everything closed at every mu
    assert all(_row(contact_rows, mu, 0.0)["n_closed_left"] == 6
               for mu in (0.08, 0.20, 0.32))
    # Fig. 5.1(b): the normal force of one side falls as mu rises (e_z = 0.47 mm)
    fn = [_row(contact_rows, mu, 0.47e-3)["F_N_L"] for mu in (0.08, 0.20, 0.32)]
    assert fn[0] > fn[1] > fn[2]
    # and is smaller with the larger welding (weaker attraction)
    assert _row(contact_rows, 0.08, 0.8e-3)["F_N_L"] < fn[0]


# --- Fig. 5.3: the 28 Hz mode's window ---------------------------------------------------
def test_asym2_unstable_window(models):
    # Thesis: Re(lambda_4) > 0 below ~70 km/h, max near 20 km/h, negative below ~10 km/h.
    # Here (kappa = 1): crossings ~65 and ~6.6 km/h, max ~3.4 1/s near 12 km/h.
    f = {v: re_of(models, "original", v, "asym2") for v in (72, 40, 15, 3)}
    assert all(25.0 < m.freq_hz < 31.0 for m in f.values())  # 28 Hz +- 10 %
    assert f[72].re < 0.0
    assert f[40].re > 0.5 and f[15].re > 0.5
    assert f[15].re > f[40].re  # grows towards the ~20 km/h range
    assert f[3].re < -1.0  # lateral friction damping ~ mu F_N / v recovers stability


def test_braking_state_frequencies(models):
    # Targets (thesis 2.3/5.2): asym1 ~8, sym1 ~18, asym2 ~28 Hz. Reached at 20 km/h:
    # lateral 8.5, asym1 11.3 (missed, plant/frame/NOTES.md), sym1 17.0, asym2 27.7 Hz.
    op = op_at(models, "original", 20)
    by = {m.label: m.freq_hz for m in frame_modes(models["original"], op)}
    assert by["sym1"] == pytest.approx(18.0, rel=0.10)
    assert by["asym2"] == pytest.approx(28.0, rel=0.10)
    assert 7.0 < by["lateral"] < 10.5
    assert 9.0 < by["asym1"] < 13.0


def test_low_speed_symmetric_instability(models):
    # Thesis 5.2: a symmetric mode (lambda_3, 18 Hz) becomes unstable at low speed, maximum
    # below 8 km/h where it exceeds Re(lambda_4). Here the signature sits in the 2nd
    # symmetric mode (31 Hz): unstable 16.1-4.1 km/h, +0.24 1/s at 8 km/h, > Re(asym2)
    # at 5 km/h (+0.15 vs -1.68); sym1 (17 Hz) stays stable (-0.45 at 8 km/h).
    # Sensitivity study: plant/frame/NOTES.md, experiments/frame/sym1_sensitivity.py.
    s30, s8, s5 = (re_of(models, "original", v, "sym2") for v in (30, 8, 5))
    assert s30.re < -0.2 and s8.re > 0.1 and s5.re > 0.0
    assert s8.freq_hz == pytest.approx(31.1, rel=0.05)
    assert s5.re > re_of(models, "original", 5, "asym2").re
    assert re_of(models, "original", 8, "sym1").re < 0.0  # not reproduced in sym1
    # Design 3 leaves it unchanged (symmetric modes, docs/model_notes.md); thesis 6.2.2: a small
    # unstable area remains for D3 at low speed
    # (solved here from the original's state, not through the op_at cache, whose
    # warm starts from the nearest cached speed would change the other tests' branches)
    op3 = frame_steady_state(models["d3"], P.replace(v=8 * KMH),
                             x0=op_at(models, "original", 8).x)
    s8_d3 = mode_by_label(frame_modes(models["d3"], op3), "sym2")
    assert s8_d3.re == pytest.approx(s8.re, rel=1e-6)


# --- chapter 6 designs -------------------------------------------------------------------
def test_design3_structural_oracle(models):
    # docs/model_notes.md: wiring leaves every left/right-symmetric mode unchanged (the mirror
    # A<->C, B<->D maps both netlists onto themselves and in the symmetric subspace every
    # loop carries the same current) -> equal to round-off.
    s0 = re_of(models, "original", 20, "sym1")
    s3 = re_of(models, "d3", 20, "sym1")
    assert s3.re == pytest.approx(s0.re, rel=1e-7)
    assert s3.freq_hz == pytest.approx(s0.freq_hz, rel=1e-9)
    # Design 3 makes asym2 stable where the original is unstable (thesis 6.2)
    a0, a3 = re_of(models, "original", 20, "asym2"), re_of(models, "d3", 20, "asym2")
    assert a0.re > 0.0 > a3.re
    # ... and close to all-parallel wiring (exact only with front/rear symmetry; our frame
    # has the stops and cylinders at the front only). At 20 km/h: original +2.61,
    # d3 -0.43, parallel -0.27 1/s: d3 lies within 10 % of the original-parallel distance.
    ap = re_of(models, "parallel", 20, "asym2")
    assert abs(a3.re - ap.re) < 0.1 * abs(a0.re - ap.re)


def test_design2_stable_with_higher_brake_force(models):
    # Thesis 6.2: Design 2 stable over 0-72 km/h with higher brake force.
    for v in (40, 20, 7):
        op = op_at(models, "d2", v)
        mr = max(m.re for m in frame_modes(models["d2"], op) if m.freq_hz < 60)
        assert mr < 0.0, f"d2 unstable at {v} km/h"
        assert op.outputs["F_B"] > op_at(models, "original", v).outputs["F_B"]


def test_design1_shifts_onset(models):
    # Thesis: Design 1 shrinks the unstable region. Here the onset moves from ~66 to
    # ~57 km/h (at 60 km/h: original +0.12, d1 -0.10 1/s) but the window reaches lower
    # (~4 km/h instead of ~6), plant/frame/NOTES.md.
    assert re_of(models, "original", 60, "asym2").re > 0.05
    assert re_of(models, "d1", 60, "asym2").re < -0.05
    # stiffer frame at equal mass: asym2 27.6 -> 29.8 Hz
    assert re_of(models, "d1", 60, "asym2").freq_hz > 1.05 * re_of(
        models, "original", 60, "asym2").freq_hz


# --- outputs and inputs ----------------------------------------------------------------
def test_contacts_output(models):
    c = contacts(op_at(models, "original", 20))
    assert list(c) == list(CONTACT_POINTS)
    assert all(set(d) >= {"closed", "F_N"} for d in c.values())
    assert not c["A2"]["closed"] and c["A2"]["F_N"] < 10.0
    assert c["A1"]["closed"] and c["A1"]["F_N"] > 1000.0


def test_designs_and_bad_input(tmp_path):
    assert [lp.coils for lp in parse_grouping("A+B, C+D").loops] == [(0, 1), (2, 3)]
    with pytest.raises(ModelError, match="exactly once"):
        parse_grouping("A+B,C")
    with pytest.raises(ModelError, match="magnets A, B, C, D"):
        parse_grouping("A+E,B+C+D")
    with pytest.raises(ModelError, match="unknown"):
        frame_model("no-such-design", P)
    with pytest.raises(ParameterError, match="e_z"):
        P.replace(e_z=-1e-3)
    f = tmp_path / "designs.toml"
    f.write_text('[designs.stiff_d3]\nbase = "d3"\nstiffness_factor = 1.5\n'
                 '[designs.ring]\nnetlist = "A+B+C+D"\n', encoding="utf-8")
    got = load_designs(f)
    assert got["stiff_d3"] == Design("stiff_d3", "user design stiff_d3", "d3", 1.5, 1.0)
    m = frame_model("ring", P)
    assert m.info.netlist == "A+B+C+D" and "i_ABCD" in m.outputs
    bad = tmp_path / "bad.toml"
    bad.write_text('[designs.x]\nlever_factor = -1\n', encoding="utf-8")
    with pytest.raises(ModelError, match="lever_factor"):
        load_designs(bad, register=False)
    with pytest.raises(ModelError, match="does not exist"):
        load_designs(tmp_path / "missing.toml")


def test_mode_count_convergence():
    # Craig-Bampton: 8 vs 12 fixed-interface modes change the labelled frequencies < 1 %.
    p = P.replace(v=20 * KMH)
    out = {}
    for n in (8, 12):
        m = frame_model("original", p, n_modes=n)
        modes = frame_modes(m, frame_steady_state(m, p))
        out[n] = {md.label: md for md in modes}
    for lab in ("lateral", "asym1", "sym1", "asym2"):
        assert out[8][lab].freq_hz == pytest.approx(out[12][lab].freq_hz, rel=0.01)
    assert abs(out[8]["asym2"].re - out[12]["asym2"].re) < 0.05 * abs(out[12]["asym2"].re)


def test_cli_json(models):
    import json

    from typer.testing import CliRunner

    from mtbctl.cli import app

    r = CliRunner().invoke(app, ["contacts", "--speed-kmh", "20", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert set(d["contacts"]) == set(CONTACT_POINTS)
    assert d["contacts"]["A1"]["closed"] is True
    r = CliRunner().invoke(app, ["modes", "--speed-kmh", "20", "--design", "d3", "--json"])
    assert r.exit_code == 0, r.output
    ev = json.loads(r.output)["eigenvalues"]
    labels = {e["label"] for e in ev}
    assert {"lateral", "asym1", "sym1", "asym2"} <= labels
    assert all({"label", "freq_hz", "re", "im"} <= set(e) for e in ev)
    r = CliRunner().invoke(app, ["modes", "--design", "nope"])
    assert r.exit_code != 0


def test_vehicle_dof_and_map_consistency(models):
    # vehicle-mass DoF: m_veh dv/dt = -F_B at the braking state (prescribed-speed steady
    # state with v_veh = v)
    mv = frame_model("original", P, vehicle_dof=True)
    op = op_at(models, "original", 20)
    x = np.r_[op.x, 20 * KMH]
    xdot = mv.rhs(x, op.u, op.p)
    assert mv.state_names[-1] == "v_veh"
    assert np.abs(xdot[:-1]).max() < 1e-5
    assert xdot[-1] == pytest.approx(-op.outputs["F_B"] / P.m_veh, rel=1e-9)
    # the vectorised map (Function.map + batched Newton) agrees with point-wise analysis
    r = stability_map(models["original"], P, [25 * KMH, 20 * KMH], [0.47e-3, 0.5e-3])
    assert r["converged"].all()
    a2 = re_of(models, "original", 20, "asym2")
    assert r["re_asym2"][1, 0] == pytest.approx(a2.re, rel=1e-6, abs=1e-6)
    assert r["F_B"][1, 0] == pytest.approx(op.outputs["F_B"], rel=1e-8)


@pytest.mark.slow
def test_cli_designs_map(tmp_path):
    import json

    from typer.testing import CliRunner

    from mtbctl.cli import app

    png = tmp_path / "d.png"
    r = CliRunner().invoke(app, ["designs", "--designs", "original,d3", "--speeds-kmh", "20",
                                 "--map", "--map-size", "2x2", "--json", "--plot", str(png)])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert set(d["designs"]) == {"original", "d3"}
    row0, row3 = d["designs"]["original"][0], d["designs"]["d3"][0]
    assert row0["re_asym2"] > 0 > row3["re_asym2"]  # thesis 6.2: D3 stabilises asym2
    assert row3["F_B_rel"] == pytest.approx(1.0, rel=1e-9)  # wiring leaves F_B unchanged
    assert np.array(d["map"]["original"]["max_re"]).shape == (2, 2)
    assert png.exists() and (tmp_path / "d_map.png").exists()
    bad = CliRunner().invoke(app, ["designs", "--map", "--map-size", "1x9"])
    assert bad.exit_code != 0


def test_modal_damping_is_the_parameter_D():
    """The frame's modal damping is BrakeParams.D (Table 5.3), so ``--set D=`` reaches it:
    d(q'')/d(q') changes by exactly -2 omega_i (D2 - D1) on the modal diagonal."""
    from plant.model_info import frame_info
    from plant.symbolic import pack_params

    m = frame_model("original", P)
    info = frame_info(m)
    nq, omega = info.n_q, np.asarray(info.reduced.omega)
    x = np.zeros(m.n_states)
    u = np.full(m.n_inputs, P.u_src)

    def qdd_qd(D):
        A = np.asarray(m.jacobians(x, u, pack_params(P.replace(D=D)))[0])
        return A[nq:2 * nq, nq:2 * nq]

    diff = qdd_qd(0.03) - qdd_qd(0.01)
    np.testing.assert_allclose(diff, np.diag(-2.0 * omega * 0.02), atol=1e-9 * omega.max())
