"""Tests of the four-magnet lever model, its modal frame and the symmetry analysis.

Exact structural properties (docs/model_notes.md)
are checked to 1e-9 relative; they are identities of the model, so any change of the
physics that breaks the symmetry or the wiring logic fails them.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from plant.batch import batch_linearize
from plant.designs import Design, design_by_name
from plant.electrical import netlist_by_name
from plant.errors import ModelError, ParameterError
from plant.grid import param_grid
from plant.lever import LeverOptions, build_lever_model
from plant.lever4 import FrameParams, four_magnet_lever_model, four_magnet_patterns
from plant.linearize import linear_matrices
from plant.modal_frame import ModalFrame
from plant.models import get_model
from plant.operating_point import find_steady_state
from plant.params import BrakeParams
from plant.pattern_map import pattern_map
from plant.presets import preset
from plant.symbolic import param_symbols
from plant.symmetry import block_eigvals, decompose, label_modes, pattern_matrix
from tests.power_balances import assert_balances_hold

REL = 1e-9
CH5 = preset("thesis-ch5-lever4").replace(v_eps=0.0)
DOUBLE_PATTERNS = {"sym": (1, 1), "asym": (1, -1)}


def _A(model, params):
    return linear_matrices(model, find_steady_state(model, params)).A


def _sorted(ev):
    ev = np.asarray(ev)
    return ev[np.lexsort((ev.imag, np.round(ev.real, 6)))]


def _assert_same_eigs(a, b, rel=REL):
    a, b = _sorted(a), _sorted(b)
    assert a.shape == b.shape
    scale = max(np.abs(a).max(), np.abs(b).max())
    assert np.abs(a - b).max() <= rel * scale, (a, b)


def _equal_frame(params: BrakeParams) -> FrameParams:
    """All four frame modes at the quarter model's frequency sqrt(c_rot / I)."""
    f = math.sqrt(params.c_rot / params.I_MG0) / (2 * math.pi)
    return FrameParams(f, f, f, f, lever_ref=params.a)


# --- with all frame modes at one frequency and constant mu, k_mu (thesis-ch4) -------------
CH4 = BrakeParams()  # Table 4.1: linear friction law, kappa = 0


def test_equal_frequencies_parallel_every_pattern_is_the_single_model():
    single = np.linalg.eigvals(_A(get_model("single", CH4), CH4))
    model = four_magnet_lever_model(CH4, "parallel", _equal_frame(CH4))
    dec = decompose(_A(model, CH4), model.magnet_states, model.info.sign_patterns)
    assert dec.coupling < 1e-12
    for ev in dec.eigenvalues.values():
        _assert_same_eigs(ev, single)
    # Table 4.1 at C_rot = 1: a complex pair with positive real part (docs/model_notes.md: unstable)
    assert single.real.max() > 0


def test_equal_frequencies_original_wiring_amplifies_opposed_series_pairs():
    single = np.linalg.eigvals(_A(get_model("single", CH4), CH4))
    dmodel = get_model("double-series", CH4)
    ddec = decompose(_A(dmodel, CH4), dmodel.magnet_states, DOUBLE_PATTERNS)
    _assert_same_eigs(ddec.eigenvalues["sym"], single)  # (4.35): symmetric mode = single
    model = four_magnet_lever_model(CH4, "original", _equal_frame(CH4))
    dec = decompose(_A(model, CH4), model.magnet_states, model.info.sign_patterns)
    # A+D, B+C in series: in asym1 (+,-,-,+) and sym1 (+,+,+,+) the loop partners move
    # alike (parallel-like); in asym2 (+,+,-,-) and sym2 (+,-,+,-) they move oppositely.
    for name in ("asym1", "sym1"):
        _assert_same_eigs(dec.eigenvalues[name], single)
    for name in ("asym2", "sym2"):
        _assert_same_eigs(dec.eigenvalues[name], ddec.eigenvalues["asym"])
    # the series amplification (1 + 2e) makes the asymmetric double mode less stable
    assert ddec.eigenvalues["asym"].real.max() > single.real.max()


def test_equal_frequencies_design3_amplifies_the_lengthwise_opposed_patterns():
    dmodel = get_model("double-series", CH4)
    ddec = decompose(_A(dmodel, CH4), dmodel.magnet_states, DOUBLE_PATTERNS)
    model = four_magnet_lever_model(CH4, "d3", _equal_frame(CH4))
    dec = decompose(_A(model, CH4), model.magnet_states, model.info.sign_patterns)
    for name in ("asym1", "sym2"):  # A, B opposite
        _assert_same_eigs(dec.eigenvalues[name], ddec.eigenvalues["asym"])
    for name in ("sym1", "asym2"):
        _assert_same_eigs(dec.eigenvalues[name], ddec.eigenvalues["sym"])


# --- wiring designs at the chapter-5 parameter set -----------------------------------------
@pytest.mark.parametrize("sym_shape", ["inphase", "counterphase"])
@pytest.mark.parametrize("speed_kmh", [60.0, 20.0, 5.0])
def test_design3_keeps_symmetric_modes_and_its_asym2_is_all_parallel(sym_shape, speed_kmh):
    frame = FrameParams(sym_shape=sym_shape)
    p = CH5.replace(v=speed_kmh / 3.6)
    dec = {}
    for d in ("original", "d3", "parallel"):
        m = four_magnet_lever_model(p, d, frame)
        dec[d] = decompose(_A(m, p), m.magnet_states, m.info.sign_patterns)
        assert dec[d].coupling < 1e-12
    for name, pattern in frame.patterns.items():
        if pattern[0] == pattern[2] and pattern[1] == pattern[3]:  # left/right symmetric
            _assert_same_eigs(dec["d3"].eigenvalues[name], dec["original"].eigenvalues[name])
    _assert_same_eigs(dec["d3"].eigenvalues["asym2"], dec["parallel"].eigenvalues["asym2"])
    # and Design 3 lowers the 2nd asymmetric real part (thesis Fig. 6.9)
    assert (dec["d3"].eigenvalues["asym2"].real.max()
            < dec["original"].eigenvalues["asym2"].real.max())


@pytest.mark.parametrize("design", ["original", "d1", "d2", "d3", "parallel"])
def test_decomposition_reproduces_full_eigenvalues(design):
    m = four_magnet_lever_model(CH5, design)
    A = _A(m, CH5)
    assert A.shape == (12, 12)
    dec = decompose(A, m.magnet_states, m.info.sign_patterns)
    _assert_same_eigs(np.concatenate(list(dec.eigenvalues.values())), np.linalg.eigvals(A))
    stacked = block_eigvals(A[None], m.magnet_states, m.info.sign_patterns)[0]
    for k, name in enumerate(dec.eigenvalues):
        _assert_same_eigs(stacked[k], dec.eigenvalues[name])
    w, V = np.linalg.eig(A)
    labels, part = label_modes(V, m.magnet_states, m.info.sign_patterns)
    assert part.max(axis=1).min() > 1 - 1e-9  # every mode lives in one pattern
    for lam, lab in zip(w, labels):
        assert np.min(np.abs(dec.eigenvalues[lab] - lam)) <= REL * np.abs(w).max()


def test_frequencies_with_magnets_on_are_raised_by_magnetic_centring():
    # docs/model_notes.md: frame-only 8/18/28 Hz become about 14-17/21-24/30-32 Hz
    m = four_magnet_lever_model(CH5)
    dec = decompose(_A(m, CH5), m.magnet_states, m.info.sign_patterns)
    f = {k: np.abs(ev.imag).max() / (2 * np.pi) for k, ev in dec.eigenvalues.items()}
    assert 14 <= f["asym1"] <= 17.5
    assert 21 <= f["sym1"] <= 24
    assert 30 <= f["asym2"] <= 32.5


# --- lateral friction -------------------------------------------------------------------------
def _asym2_re(kappa, speeds_kmh):
    m = four_magnet_lever_model(CH5)
    pm = pattern_map(m, CH5, {"kappa": [kappa], "v": np.asarray(speeds_kmh) / 3.6})
    assert pm.ok.all() and np.nanmax(pm.residual) < 1e-8
    return pm.re[0, :, pm.patterns.index("asym2")]


def test_without_lateral_friction_asym2_rises_monotonically_as_speed_falls():
    speeds = np.linspace(100.0, 1.0, 60)  # falling speed
    re = _asym2_re(0.0, speeds)
    assert np.all(np.diff(re) > 0)


@pytest.mark.parametrize("kappa", [0.05, 0.15, 1.0])
def test_with_lateral_friction_asym2_falls_again_at_low_speed(kappa):
    speeds = np.linspace(100.0, 1.0, 100)
    re = _asym2_re(kappa, speeds)
    i10 = int(np.argmin(np.abs(speeds - 10.0)))
    # below 10 km/h the pair is damped ever more strongly as the speed falls (until it
    # becomes overdamped at kappa = 1); Re at 1 km/h below the value at 10 km/h
    assert re[-1] < re[i10] <= re.max()
    assert np.all(np.diff(re[i10:-5]) < 0)
    assert re[-1] < 0  # l^2 kappa mu F_N / v dominates near standstill


def test_lateral_friction_linearises_to_l2_kappa_mu_FN_over_v():
    p0 = preset("thesis-ch5").replace(v_eps=0.0, v=3.0)
    single0 = get_model("single", p0)
    p1 = p0.replace(kappa=0.4)
    single1 = get_model("single", p1)
    op0, op1 = find_steady_state(single0, p0), find_steady_state(single1, p1)
    np.testing.assert_allclose(op1.x, op0.x, rtol=1e-12)  # no effect on the steady state
    A0, A1 = linear_matrices(single0, op0).A, linear_matrices(single1, op1).A
    mu, F_N = op1.outputs["mu"], op1.outputs["F_N"]
    expected = -(p1.l ** 2) * p1.kappa * mu * F_N / p1.v / p1.I_MG0
    assert abs((A1[1, 1] - A0[1, 1]) - expected) <= REL * abs(expected)
    A1[1, 1] = A0[1, 1]
    np.testing.assert_allclose(A1, A0, rtol=1e-10, atol=1e-12)


# --- N = 2 and N = 1 of the same builder ----------------------------------------------------
@pytest.mark.parametrize("wiring", ["series", "parallel"])
def test_n2_modal_frame_reproduces_the_double_model(wiring):
    p = CH4
    f = math.sqrt(p.c_rot / p.I_MG0) / (2 * math.pi)
    ref = get_model(f"double-{wiring}", p)
    modal = build_lever_model(
        "double-modal", ModalFrame([(1, 1), (1, -1)], [f, f]), netlist_by_name(wiring),
        LeverOptions(),
    )
    A_ref, A_mod = _A(ref, p), _A(modal, p)
    np.testing.assert_allclose(A_mod, A_ref, rtol=REL, atol=REL * np.abs(A_ref).max())
    _assert_same_eigs(np.linalg.eigvals(A_mod), np.linalg.eigvals(A_ref))


def test_n2_modal_frame_with_unequal_modes_equals_double_model_with_c_x():
    p = CH4
    f_sym, f_asym = 23.0, 31.0
    k_asym = p.I_MG0 * (2 * math.pi * f_asym) ** 2
    d_asym = 2.0 * (2 * math.pi * f_asym) * p.D  # printed convention (3.2)
    f_sym = math.sqrt(p.c_rot / p.I_MG0) / (2 * math.pi)  # the symmetric stiffness is c_rot
    q = p.replace(c_x=k_asym / (2 * p.b ** 2), d_x=d_asym / (2 * p.b ** 2))
    ref = get_model("double-series", q)
    modal = build_lever_model(
        "double-modal", ModalFrame([(1, 1), (1, -1)], [f_sym, f_asym]),
        netlist_by_name("series"), LeverOptions(),
    )
    _assert_same_eigs(np.linalg.eigvals(_A(modal, q)), np.linalg.eigvals(_A(ref, q)))


def test_n1_modal_frame_is_the_single_model():
    p = CH4
    f = math.sqrt(p.c_rot / p.I_MG0) / (2 * math.pi)
    modal = build_lever_model("single-modal", ModalFrame([(1,)], [f]),
                              netlist_by_name("single"), LeverOptions())
    _assert_same_eigs(np.linalg.eigvals(_A(modal, p)),
                      np.linalg.eigvals(_A(get_model("single", p), p)))


# --- modal synthesis, designs, validation -----------------------------------------------------
def _frame_numeric(frame, params):
    p, P = param_symbols()
    M, K, D = frame.matrices(P, params.damping_convention)
    from plant.symbolic import pack_params

    fn = ca.Function("mkd", [p], [M, K, D])
    return [np.asarray(x) for x in fn(pack_params(params))]


def test_modal_synthesis_reproduces_frame_frequencies_and_d1_scales_them():
    fp = FrameParams()
    M, K, _ = _frame_numeric(fp.frame(), CH5)
    w = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)) / (2 * np.pi)
    np.testing.assert_allclose(w, [8.0, 18.0, 28.0, 40.0], rtol=1e-12)
    M1, K1, _ = _frame_numeric(fp.frame(stiffness_factor=1.2), CH5)
    np.testing.assert_allclose(M1, M, rtol=0)  # equal mass
    np.testing.assert_allclose(K1, 1.2 * K, rtol=1e-14)
    # the mode shapes are the patterns: K psi = k psi
    for name, pat in fp.patterns.items():
        s = np.asarray(pat, float)
        k = CH5.m_MG * fp.lever_ref ** 2 * (2 * np.pi * fp.frequencies_hz[name]) ** 2
        np.testing.assert_allclose(K @ s, k * s, rtol=1e-12)


def test_design2_shortens_the_lever_inside_the_model():
    m0 = four_magnet_lever_model(CH5, "original")
    m2 = get_model("four-magnet-lever", CH5, design="d2")
    assert m2.info.lever_factor == 0.5
    dec0 = decompose(_A(m0, CH5), m0.magnet_states, m0.info.sign_patterns)
    dec2 = decompose(_A(m2, CH5), m2.magnet_states, m2.info.sign_patterns)
    for name in dec0.eigenvalues:  # smaller inertia at the same frame stiffness
        assert (np.abs(dec2.eigenvalues[name].imag).max()
                > np.abs(dec0.eigenvalues[name].imag).max())
        assert dec2.eigenvalues[name].real.max() < 0  # Design 2 stable (thesis Fig. 6.8)


def test_registry_and_names():
    m = get_model("four-magnet-lever", CH5, design="d3")
    assert m.info.netlist == "d3"
    assert m.state_names[:3] == ("alpha_A", "omega_A", "phi_A")
    assert {"i_AB", "i_CD", "F_B", "F_B_D"} <= set(m.output_names)
    assert get_model("four-magnet-lever", CH5).info.netlist == "original"
    assert "i_AD" in get_model("four-magnet-lever", CH5).output_names
    assert list(four_magnet_patterns("counterphase")) == ["asym1", "sym1", "asym2", "sym2"]
    assert four_magnet_patterns("counterphase")["sym1"] == (1, -1, 1, -1)


def test_bad_inputs_raise_typed_errors():
    with pytest.raises(ParameterError, match="f_asym2"):
        FrameParams(f_asym2=-28.0)
    with pytest.raises(ParameterError, match="sym_shape"):
        FrameParams(sym_shape="diagonal")
    with pytest.raises(ModelError, match="not orthogonal"):
        ModalFrame([(1, 1), (1, 0)], [8.0, 18.0])
    with pytest.raises(ModelError, match="one frequency per mode"):
        ModalFrame([(1, 1), (1, -1)], [8.0])
    with pytest.raises(ModelError, match="not orthogonal"):
        pattern_matrix({"a": (1, 1, 1, 1), "b": (1, 1, 1, -1), "c": (1, 0, 0, 0),
                        "d": (0, 1, 0, 0)})
    with pytest.raises(ModelError, match="design"):
        four_magnet_lever_model(CH5, "d9")
    with pytest.raises(ModelError, match="stiffness_factor"):
        four_magnet_lever_model(CH5, Design("x", "x", stiffness_factor=0.0))


# --- batch path -------------------------------------------------------------------------------
def test_batch_linearizer_equals_pointwise_steady_state_and_jacobian():
    m = four_magnet_lever_model(CH5, "original")
    speeds = np.array([80.0, 20.0, 3.0]) / 3.6
    grid = param_grid(CH5, {"v": speeds})
    res = batch_linearize(m, grid.P, grid=grid, n_newton=6)
    assert res.ok.all() and not res.redone.any()
    for k, v in enumerate(speeds):
        p = CH5.replace(v=float(v))
        op = find_steady_state(m, p)
        np.testing.assert_allclose(res.x[k], op.x, rtol=1e-10, atol=1e-14)
        A = linear_matrices(m, op).A
        np.testing.assert_allclose(res.A[k], A, rtol=1e-9, atol=1e-9 * np.abs(A).max())
    assert res.residual.max() < 1e-8


def test_pattern_map_blocks_equal_full_eigenvalue_labelling():
    m = four_magnet_lever_model(CH5, "original")
    axes = {"kappa": [0.0, 0.15, 1.0], "v": np.array([90.0, 30.0, 8.0, 2.0]) / 3.6}
    a = pattern_map(m, CH5, axes, threads=2)
    b = pattern_map(m, CH5, axes, method="full")
    np.testing.assert_allclose(a.re, b.re, rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(a.freq_hz, b.freq_hz, rtol=1e-8, atol=1e-8)
    assert a.re.shape == (3, 4, 4) and a.patterns == ("asym1", "sym1", "asym2", "sym2")


# --- model identities shared with the other lever models ---------------------------------------
@pytest.mark.parametrize("design", ["original", "d2", "d3"])
def test_power_balances_hold_with_the_modal_frame(design):
    """Energy balance (4.21)-(4.34) per subsystem closes at any state: the synthesised
    K and D_m enter the equations of motion and the power terms consistently."""
    from plant.symbolic import pack_params

    model = four_magnet_lever_model(CH5, design)
    p = pack_params(CH5.replace(kappa=0.3))
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rng.normal(size=12) * np.tile([3e-3, 0.5, 2e-3], 4)
        x[2::3] += 6e-3
        y = model.output_values(x, [rng.uniform(50, 150)], p)
        assert_balances_hold(y)


def test_named_statespace_and_counterphase_registration():
    from plant.linearize import linearize

    m = get_model("four-magnet-lever-counterphase", CH5, design="d3")
    assert m.info.sign_patterns["sym1"] == (1, -1, 1, -1)
    sys = linearize(m, find_steady_state(m, CH5))
    assert sys.state_labels == list(m.state_names) and sys.nstates == 12
    assert {"F_B", "i_AB", "i_CD"} <= set(sys.output_labels)


def test_split_lateral_law_is_chapter4_friction_at_kappa0_and_linearises_like_vector():
    from plant.symbolic import pack_params

    split = four_magnet_lever_model(CH5, "original")  # default lateral_law="split"
    vector = four_magnet_lever_model(CH5, "original", lateral_law="vector")
    none = build_lever_model(
        "no-lateral", FrameParams().frame(), netlist_by_name("original"),
        LeverOptions(friction_law="fit", lateral_friction=False),
    )
    rng = np.random.default_rng(2)
    p0 = pack_params(CH5.replace(kappa=0.0, v=2.0))
    for _ in range(4):  # large lateral sliding l omega ~ v
        x = rng.normal(size=12) * np.tile([5e-3, 5.0, 2e-3], 4)
        x[2::3] += 6e-3
        np.testing.assert_allclose(split.rhs(x, [120.0], p0), none.rhs(x, [120.0], p0),
                                   rtol=1e-12, atol=1e-12)
        p1 = pack_params(CH5.replace(kappa=0.5, v=2.0))
        assert np.abs(split.rhs(x, [120.0], p1) - vector.rhs(x, [120.0], p1)).max() > 1e-3
    p = CH5.replace(v=10 / 3.6)
    A_s, A_v = _A(split, p), _A(vector, p)
    np.testing.assert_allclose(A_s, A_v, rtol=1e-9, atol=1e-9 * np.abs(A_v).max())
    with pytest.raises(ModelError, match="lateral_law"):
        four_magnet_lever_model(CH5, lateral_law="elliptic")


def test_in_function_pattern_blocks_equal_numpy_blocks():
    m = four_magnet_lever_model(CH5, "d3")
    pats = m.info.sign_patterns
    P = param_grid(CH5, {"v": np.array([70.0, 15.0]) / 3.6}).P
    ref = batch_linearize(m, P, n_newton=6)
    fast = batch_linearize(m, P, n_newton=6, patterns=pats, full=False)
    assert fast.A is None and fast.B is None and fast.blocks.shape == (2, 4, 3, 3)
    assert fast.patterns == tuple(pats)
    for k in range(2):
        dec = decompose(ref.A[k], m.magnet_states, pats)
        for i, name in enumerate(pats):
            np.testing.assert_allclose(fast.blocks[k, i], dec.blocks[name], rtol=1e-10,
                                       atol=1e-10 * np.abs(ref.A[k]).max())
    a = pattern_map(m, CH5, {"v": [20 / 3.6]})
    b = pattern_map(m, CH5, {"v": [20 / 3.6]}, method="full")
    np.testing.assert_allclose(a.re, b.re, rtol=1e-9)


def test_nonlinear_response_near_the_steady_state_follows_the_linearisation():
    """Small asym2 perturbation: the nonlinear model (cvodes) against expm(A t)."""
    from scipy.linalg import expm

    from plant.symbolic import pack_params

    m = four_magnet_lever_model(CH5, "original")
    op = find_steady_state(m, CH5)
    A = linear_matrices(m, op).A
    s = np.asarray(m.info.sign_patterns["asym2"], float) / 2
    dx = np.zeros(12)
    dx[0::3] = 1e-6 * s  # alpha of each magnet in the asym2 pattern
    t_end = 0.2
    x = ca.SX.sym("x", 12)
    f = m.f(x, op.u, pack_params(CH5))
    sim = ca.integrator("sim", "cvodes", {"x": x, "ode": f}, 0.0, t_end,
                        {"abstol": 1e-16, "reltol": 1e-12})
    x_nl = np.asarray(sim(x0=op.x + dx)["xf"]).ravel() - op.x
    x_lin = expm(A * t_end) @ dx
    assert np.abs(x_nl - x_lin).max() <= 1e-3 * np.abs(x_lin).max()
    # the symmetric steady state is not disturbed: the response stays in the pattern
    T = decompose(A, m.magnet_states, m.info.sign_patterns).transform
    q = T @ x_nl
    assert np.abs(np.delete(q, [6, 7, 8])).max() <= 1e-6 * np.abs(q[6:9]).max()


@pytest.mark.parametrize("with_grid", [True, False])
def test_batch_fallback_redoes_points_the_unrolled_newton_misses(with_grid):
    m = four_magnet_lever_model(CH5, "original")
    grid = param_grid(CH5, {"v": np.array([30.0, 3.0]) / 3.6})
    g = grid if with_grid else None
    short = batch_linearize(m, grid.P, grid=g, n_newton=1, fallback=False)
    assert np.all(short.residual > 1e-8) and np.isnan(short.A).all()
    assert not short.ok.any()
    fixed = batch_linearize(m, grid.P, grid=g, n_newton=1, patterns=m.info.sign_patterns)
    ref = batch_linearize(m, grid.P, grid=g, n_newton=6)
    assert fixed.redone.all() and fixed.ok.all() and not ref.redone.any()
    np.testing.assert_allclose(fixed.A, ref.A, rtol=1e-8, atol=1e-8 * np.abs(ref.A).max())
    assert np.all(np.isfinite(fixed.blocks)) and fixed.residual.max() < 1e-8
    # the redone blocks are those of the redone full matrices
    T = decompose(ref.A[0], m.magnet_states, m.info.sign_patterns).transform
    for k in range(2):
        Aq = T @ fixed.A[k] @ T.T
        for i in range(4):
            np.testing.assert_allclose(fixed.blocks[k, i], Aq[3 * i:3 * i + 3, 3 * i:3 * i + 3],
                                       rtol=1e-12, atol=1e-12 * np.abs(Aq).max())


def test_threaded_batch_equals_serial():
    m = four_magnet_lever_model(CH5, "original")
    grid = param_grid(CH5, {"kappa": np.linspace(0, 1, 10), "v": np.linspace(1, 100, 21) / 3.6})
    calls = []
    r1 = batch_linearize(m, grid.P, n_newton=6)
    r2 = batch_linearize(m, grid.P, n_newton=6, threads=2, chunk=40,
                         progress=lambda done, total, label: calls.append((done, total)))
    np.testing.assert_array_equal(r1.A, r2.A)
    np.testing.assert_array_equal(r1.x, r2.x)
    assert calls[-1] == (210, 210) and len(calls) == 6  # 6 chunks, the last one padded


# --- each pattern block is a single-magnet model with hand-derived parameters -------------
def _pattern_block_by_hand(p: BrakeParams, design: str, pattern, frame: FrameParams,
                           name: str) -> np.ndarray:
    """The linearisation (alpha, omega, phi) of one sign-pattern block, derived by hand from
    a single-magnet model.

    Steady state: every lever deflects alike in its own convention (friction torque), the
    (+,+,+,+) mode of modal stiffness k_0, so the single model with c_rot = k_0 has the
    same steady state. In a frame mode psi_k every lever then sees
    I alpha'' + k_k alpha + d_k alpha' = torque, with k_k = s m_MG lever_ref^2 (2 pi f_k)^2
    (s: stiffness factor) and d_k = 2 sqrt(k_k / I) D (printed (3.2)): the omega row
    changes by -(k_k - k_0)/I and -(d_k - d_0)/I. Electrics: loops of two coils have
    2 R_el and 2 u_src. Partners that move alike share the flux change, the single
    magnet's law. Partners that move oppositely keep the loop current at u/R_el (their
    flux changes cancel in Kirchhoff's law), so G phi' = N u/R_el - R_m phi; a single
    magnet obeys (G' + N^2/R') phi' = N u'/R' - R_m phi: equal for R' = 2 N^2/G,
    G' = G/2, u' = R' u/R_el, with the same steady state.
    """
    assert p.damping_convention == "printed"
    d = design_by_name(design)
    a = p.a * d.lever_factor
    inertia = p.m_MG * a ** 2
    pats, freqs = frame.patterns, frame.frequencies_hz
    in_phase = next(k for k, pat in pats.items() if all(x == 1 for x in pat))

    def stiffness(mode):
        return d.stiffness_factor * p.m_MG * frame.lever_ref ** 2 * (2 * math.pi
                                                                      * freqs[mode]) ** 2

    def damping(k):
        return 2.0 * math.sqrt(k / inertia) * p.D

    k0, kk = stiffness(in_phase), stiffness(name)
    eq = p.replace(C_rot=k0 / p.c_rot0, a=a)
    net = netlist_by_name(d.netlist or "original")
    opposed = [pattern[loop.coils[0]] != pattern[loop.coils[1]]
               for loop in net.loops if len(loop.coils) == 2]
    assert len(set(opposed)) <= 1  # one kind of loop per pattern (left/right symmetry)
    if opposed and opposed[0]:
        R_eq = 2 * p.N ** 2 / p.G
        eq = eq.replace(G=p.G / 2, R_el=R_eq, u_src=R_eq * p.u_src / p.R_el)
    A = _A(get_model("single", eq), eq).copy()
    A[1, 0] -= (kk - k0) / inertia
    A[1, 1] -= (damping(kk) - damping(k0)) / inertia
    return A


@pytest.mark.parametrize("design", ["original", "d1", "d2", "d3", "parallel"])
@pytest.mark.parametrize("speed_kmh", [60.0, 5.0])
@pytest.mark.parametrize("sym_shape", ["inphase", "counterphase"])
def test_every_pattern_block_is_a_hand_derived_single_magnet_model(design, speed_kmh,
                                                                   sym_shape):
    p = CH5.replace(v=speed_kmh / 3.6)
    frame = FrameParams(sym_shape=sym_shape)
    m = four_magnet_lever_model(p, design, frame)
    dec = decompose(_A(m, p), m.magnet_states, m.info.sign_patterns)
    assert dec.coupling < 1e-12
    for name, pattern in frame.patterns.items():
        A = _pattern_block_by_hand(p, design, pattern, frame, name)
        _assert_same_eigs(dec.eigenvalues[name], np.linalg.eigvals(A))


#: Leading complex pair (Re, Im) and the real eigenvalue (1/s) of each pattern block at
#: preset thesis-ch5-lever4 with v_eps = 0 (exact |v|), recorded from this model; the
#: hand-derived single-magnet blocks above give the same to 1e-15 relative, and so does
#: the linear friction law with the fit's mu and slope (to 1e-12).
PINNED_EIGENVALUES = {
    ("original", 60.0): {
        "asym1": (2.097622577317e+00, 1.025178973465e+02, -4.471296680640e+01),
        "sym1": (7.306182390177e-01, 1.437881203238e+02, -4.253746349044e+01),
        "asym2": (8.799745915172e-01, 1.992787167028e+02, -2.826837652277e+02),
        "sym2": (1.741016173530e-01, 2.677963887050e+02, -2.819422257121e+02),
    },
    ("original", 20.0): {
        "asym1": (5.160997557982e+00, 9.476898633608e+01, -5.609905172671e+01),
        "sym1": (1.763691135074e+00, 1.374396921999e+02, -4.986294424154e+01),
        "asym2": (1.962984111200e+00, 1.980108934382e+02, -3.061031016067e+02),
        "sym2": (8.260758668528e-01, 2.663208772309e+02, -3.044994915508e+02),
    },
    ("original", 5.0): {
        "asym1": (8.700516646129e-01, 8.903114534650e+01, -6.973781031557e+01),
        "sym1": (-5.153554584109e+00, 1.321694754527e+02, -5.824910317876e+01),
        "asym2": (-5.572785498445e+00, 1.975424121128e+02, -3.305160619719e+02),
        "sym2": (-7.053834294454e+00, 2.654903229810e+02, -3.282241708126e+02),
    },
    ("d3", 60.0): {
        "asym1": (1.971560276945e+00, 1.076751972998e+02, -2.837499258773e+02),
        "sym1": (7.306182390177e-01, 1.437881203238e+02, -4.253746349044e+01),
        "asym2": (-1.421232241034e-01, 1.969364675866e+02, -4.135048592484e+01),
        "sym2": (1.741016173530e-01, 2.677963887050e+02, -2.819422257121e+02),
    },
    ("d3", 20.0): {
        "asym1": (3.603269862051e+00, 1.070599286430e+02, -3.082666623872e+02),
        "sym1": (1.763691135074e+00, 1.374396921999e+02, -4.986294424154e+01),
        "asym2": (-2.011641630032e-01, 1.920468261837e+02, -4.649173900602e+01),
        "sym2": (8.260758668528e-01, 2.663208772309e+02, -3.044994915508e+02),
    },
    ("d3", 5.0): {
        "asym1": (-3.529435046786e+00, 1.076648647533e+02, -3.334857521539e+02),
        "sym1": (-5.153554584109e+00, 1.321694754527e+02, -5.824910317876e+01),
        "asym2": (-8.508216816653e+00, 1.879421038560e+02, -5.209828407431e+01),
        "sym2": (-7.053834294454e+00, 2.654903229810e+02, -3.282241708126e+02),
    },
}


@pytest.mark.parametrize("law", ["fit", "linear"])
@pytest.mark.parametrize(("design", "speed_kmh"), list(PINNED_EIGENVALUES))
def test_eigenvalues_at_fixed_speeds_are_pinned(design, speed_kmh, law):
    """The fit law (2.3) and the linear law with the fit's mu and slope at that speed
    (Section 3.1.1) are two code paths to the same linearisation."""
    from plant.friction import mu_fit, mu_fit_slope

    v = speed_kmh / 3.6
    p = CH5.replace(v=v)
    if law == "linear":
        p = p.replace(friction_law="linear", mu_G=float(mu_fit(v, "mean")),
                      k_mu=float(mu_fit_slope(v, "mean")))
    m = four_magnet_lever_model(p, design)
    dec = decompose(_A(m, p), m.magnet_states, m.info.sign_patterns)
    for name, (re_ref, im_ref, real_ref) in PINNED_EIGENVALUES[(design, speed_kmh)].items():
        ev = dec.eigenvalues[name]
        pair = ev[np.argmax(ev.imag)]
        real = ev[np.abs(ev.imag) < 1e-9 * np.abs(ev).max()]
        assert real.size == 1, ev
        tol = 1e-9 * max(abs(complex(re_ref, im_ref)), abs(real_ref))
        assert abs(pair.real - re_ref) <= tol, (name, pair, re_ref)
        assert abs(pair.imag - im_ref) <= tol, (name, pair, im_ref)
        assert abs(real[0].real - real_ref) <= tol, (name, real, real_ref)
