"""Chapter-4 stability analysis: labels, criteria, Hurwitz, borders, loci, maps.

Reference numbers: thesis ch. 4 (Fig. 4.1, 4.2, 4.3, 4.4, 4.14, 4.16) read as fixed in
docs/model_notes.md (canonical reading of Table 4.1).
"""

from __future__ import annotations

import numpy as np
import pytest

from plant.borders import find_borders
from plant.criteria import (
    block_coefficients,
    characteristic_polynomial,
    hurwitz_matrix,
    hurwitz_minors,
    hurwitz_stable,
    monotone_criterion,
    oscillatory_criterion,
    polynomial_from_coefficients,
    stodola,
)
from plant.eigen import label_eigenvalues, label_eigenvalues_batch, symmetry_basis
from plant.errors import ModelError, ParameterError
from plant.grid import param_grid
from plant.linearize import linearize_at
from plant.maps import stability_map
from plant.models import get_model
from plant.params import BrakeParams
from plant.rootlocus import root_locus
from plant.stability import analyse
from plant.sweep import evaluate_grid

P0 = BrakeParams()


@pytest.fixture(scope="module")
def models():
    return {n: get_model(n, P0) for n in ("single", "double-series", "double-parallel")}


# --- eigenvalues and labels ---------------------------------------------------------
def test_roots_at_c_rot_1(models):
    """Fig. 4.1: one negative real root, an unstable pair near 26 Hz (model notes: -45.4)."""
    rep = analyse(models["single"], P0)
    real = [e for e in rep.eigen.eigenvalues if e.label == "real"]
    pair = [e for e in rep.eigen.eigenvalues if e.label != "real"]
    assert len(real) == 1 and len(pair) == 2
    assert real[0].value.real == pytest.approx(-45.40, abs=0.01)
    assert pair[0].value.real == pytest.approx(1.293, abs=1e-3)
    assert pair[0].freq_hz == pytest.approx(26.2, abs=0.05)
    assert pair[0].damping_ratio < 0
    # Stodola (1.7) is only necessary: all coefficients of (4.12) are positive here, but
    # the Hurwitz minor H_2 (4.14) is negative -> oscillatory instability
    assert rep.stodola and not rep.stable
    assert rep.hurwitz_minors[1] < 0 < rep.hurwitz_minors[0]


def test_parallel_coinciding_pairs_labelled(models):
    """Identical magnets: the parallel model's two pairs coincide exactly, and still get
    one symmetric and one asymmetric label each (symmetry-adapted blocks)."""
    rep = analyse(models["double-parallel"], P0)
    assert rep.eigen.method == "blocks"
    labels = [e.label for e in rep.eigen.eigenvalues]
    assert labels.count("symmetric") == 2 and labels.count("asymmetric") == 2
    assert labels.count("real") == 2
    s = rep.eigen.of("symmetric")
    a = rep.eigen.of("asymmetric")
    np.testing.assert_allclose(np.sort_complex(s), np.sort_complex(a), rtol=1e-12)
    single = analyse(models["single"], P0).eigen.of("oscillatory")
    np.testing.assert_allclose(np.sort_complex(s), np.sort_complex(single), rtol=1e-10)


def test_series_symmetric_equals_single_and_asymmetric_is_less_stable(models):
    """Sec. 4.4: the symmetric mode is the same in series and parallel; the series
    connection destabilises the asymmetric mode (Fig. 4.14)."""
    ser = analyse(models["double-series"], P0).eigen
    par = analyse(models["double-parallel"], P0).eigen
    np.testing.assert_allclose(np.sort_complex(ser.of("symmetric")),
                               np.sort_complex(par.of("symmetric")), rtol=1e-10)
    assert ser.max_real("asymmetric") > par.max_real("asymmetric") + 1.0


def test_projection_fallback_when_blocks_do_not_decouple(models):
    """An asymmetric perturbation couples the blocks: labels come from the eigenvector
    projections, and still name the series model's (distinct) pairs right."""
    m = models["double-series"]
    _, ss = linearize_at(m, P0)
    A = ss.A.copy()
    A[1, 2] *= 1.001  # magnet A slightly different from B
    lab = label_eigenvalues(A, m)
    assert lab.method == "projection"
    ref = label_eigenvalues(ss.A, m)
    for pat in ("symmetric", "asymmetric"):
        np.testing.assert_allclose(np.sort_complex(lab.of(pat)),
                                   np.sort_complex(ref.of(pat)), rtol=2e-3)
    assert min(e.purity for e in lab.eigenvalues) > 0.9


def test_generic_four_magnet_patterns():
    """Generic over N magnets and named patterns: a synthetic 12-state system built
    block-diagonal in the four-magnet patterns is labelled block by block."""
    pats = {"sym1": (1, 1, 1, 1), "sym2": (1, -1, 1, -1), "asym2": (1, 1, -1, -1),
            "asym1": (1, -1, -1, 1)}
    ms = [(3 * j, 3 * j + 1, 3 * j + 2) for j in range(4)]
    basis = symmetry_basis(12, ms, pats)
    assert basis.complete
    rng = np.random.default_rng(1)
    blocks = {}
    Ap = np.zeros((12, 12))
    for k, (name, b) in enumerate(zip(basis.names, basis.blocks)):
        w = 2 * np.pi * (8 + 10 * k)
        blk = np.array([[0, 1, 0], [-w**2, 0.1 * (k - 1.5), -5.0], [-1.0, 0, -40 - k]])
        blk += 1e-3 * rng.standard_normal((3, 3))
        blocks[name] = np.linalg.eigvals(blk)
        Ap[np.ix_(b, b)] = blk
    A = basis.T.T @ Ap @ basis.T
    lab = label_eigenvalues(A, patterns=pats, magnet_states=ms)
    assert lab.method == "blocks"
    for name, ref in blocks.items():
        got = np.array([e.value for e in lab.eigenvalues if e.pattern == name])
        np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(ref), rtol=1e-9)


def test_batch_labels_equal_point_labels(models):
    m = models["double-series"]
    ev = evaluate_grid(m, param_grid(P0, {"C_rot": [0.7, 1.9, 2.8]}))
    for k, c in enumerate((0.7, 1.9, 2.8)):
        lab = analyse(m, P0.replace(C_rot=c)).eigen
        for pat in ("symmetric", "asymmetric"):
            assert ev.labels.max_real(pat)[k] == pytest.approx(lab.max_real(pat), rel=1e-9)


# --- polynomial, Stodola, Hurwitz -----------------------------------------------------
def test_hurwitz_matrix_order_3_is_4_13():
    a1, a2, a3 = 2.0, 3.0, 5.0
    H = hurwitz_matrix([1.0, a1, a2, a3])
    np.testing.assert_array_equal(H, [[a1, 1, 0], [a3, a2, a1], [0, 0, a3]])
    np.testing.assert_allclose(hurwitz_minors([1, a1, a2, a3])[:2], [a1, a1 * a2 - a3])


@pytest.mark.parametrize("order", range(3, 9))
def test_hurwitz_minors_agree_with_eigenvalues(order):
    """Random polynomials of order 3..8: all minors > 0 iff all roots have Re < 0."""
    rng = np.random.default_rng(order)
    for trial in range(40):
        n_pairs = rng.integers(0, order // 2 + 1)
        re = -rng.uniform(0.1, 3.0, order - n_pairs)
        if trial % 2:  # make it unstable: one root (or pair) to the right
            re[rng.integers(len(re))] *= -1
        roots = list(re[: order - 2 * n_pairs].astype(complex))
        for k in range(n_pairs):
            w = rng.uniform(0.2, 3.0)
            roots += [re[order - 2 * n_pairs + k] + 1j * w, re[order - 2 * n_pairs + k] - 1j * w]
        coeffs = np.real(np.poly(roots)) * rng.uniform(0.5, 2.0)
        stable = max(np.real(roots)) < 0
        assert hurwitz_stable(coeffs) == stable
        if stable:
            assert stodola(coeffs)


def test_polynomial_from_ad_matrix_equals_4_12(models):
    rep = analyse(models["single"], P0)
    np.testing.assert_allclose(rep.polynomial, polynomial_from_coefficients(rep.coefficients),
                               rtol=1e-10)
    # H_2 of (4.14) is the oscillatory criterion (4.17) and a3 the monotone (4.16)
    a = rep.polynomial
    assert a[1] * a[2] - a[3] == pytest.approx(rep.criteria["oscillatory"], rel=1e-8)
    assert a[3] == pytest.approx(rep.criteria["monotone"], rel=1e-10)


def test_series_closed_forms_equal_asymmetric_block(models):
    """(4.39)/(4.40) with e from the AD matrix equal the criteria of the asymmetric block
    (2 c_x b^2 = c_rot); e = N^2/(2 G R_el) = 1.5 (4.37)."""
    m = models["double-series"]
    for c_rot in (0.8, 1.5, 2.5):
        rep = analyse(m, P0.replace(C_rot=c_rot))
        assert rep.coefficients["e"] == pytest.approx(P0.N**2 / (2 * P0.G * P0.R_el), rel=1e-10)
        asym = rep.mode_criteria["asymmetric"]
        assert rep.criteria["oscillatory"] == pytest.approx(asym["oscillatory"], rel=1e-8)
        assert rep.criteria["monotone"] == pytest.approx(asym["monotone"], rel=1e-10)
    par = analyse(models["double-parallel"], P0)
    assert par.coefficients["e"] == pytest.approx(0.0, abs=1e-12)


def test_parallel_hurwitz_minor_touches_zero_without_sign_change(models):
    """Why borders use max Re λ of a labelled mode: for the parallel model H_(n-1) only
    touches zero at the border (double pair), while mode:asymmetric changes sign."""
    m = models["double-parallel"]
    c = find_borders(m, P0, "C_rot", 1.0, 2.5, "mode:asymmetric").crossings[0]
    h = [hurwitz_minors(analyse(m, P0.replace(C_rot=v)).polynomial)[-2]
         for v in (c - 0.05, c + 0.05)]
    assert np.sign(h[0]) == np.sign(h[1])


# --- borders (thesis values) ------------------------------------------------------------
def test_oscillatory_border_and_parallel_border(models):
    """(4.17) changes sign near C_rot = 1.64 (Fig. 4.2(g); docs/model_notes.md: 1.57 under the
    canonical reading, within 5 %); the parallel model (Fig. 4.16(d), printed 1.66) crosses
    at the same value to 1e-3."""
    c17 = find_borders(models["single"], P0, "C_rot", 0.5, 3.0, "oscillatory").crossings
    assert len(c17) == 1
    assert c17[0] == pytest.approx(1.64, rel=0.05)
    assert c17[0] == pytest.approx(1.568, abs=2e-3)
    for mode in ("mode:symmetric", "mode:asymmetric"):
        cp = find_borders(models["double-parallel"], P0, "C_rot", 0.5, 3.0, mode).crossings
        assert len(cp) == 1 and cp[0] == pytest.approx(c17[0], abs=1e-3)


def test_series_asymmetric_border(models):
    """Fig. 4.16(d): the series model's asymmetric mode needs C_rot > 2.38 (within 5 %)."""
    b = find_borders(models["double-series"], P0, "C_rot", 0.5, 3.0, "mode:asymmetric")
    assert len(b.crossings) == 1 and b.directions == ("stabilising",)
    assert b.crossings[0] == pytest.approx(2.38, rel=0.05)
    # the model's own value, pinned: a physics error moves it far more than 1e-6
    assert b.crossings[0] == pytest.approx(2.4070931, rel=1e-6)
    osc = find_borders(models["double-series"], P0, "C_rot", 0.5, 3.0, "oscillatory")
    assert osc.crossings[0] == pytest.approx(b.crossings[0], rel=1e-6)


def test_monotone_criterion_positive(models):
    """Fig. 4.2(f): (4.16) > 0 on the whole range."""
    b = find_borders(models["single"], P0, "C_rot", 0.5, 3.0, "monotone")
    assert b.crossings == () and np.all(b.values > 0)


def test_a22_border_is_not_062(models):
    """Fig. 4.3(b) prints a22 < 0 for C_rot < 0.62; the canonical reading gives ≈ 0.16
    (docs/model_notes.md). The border is where a22 changes sign (checked against the AD matrix)."""
    b = find_borders(models["single"], P0, "C_rot", 0.05, 3.0, "a22")
    assert len(b.crossings) == 1
    assert b.crossings[0] == pytest.approx(0.16, abs=0.01)
    assert abs(b.crossings[0] - 0.62) > 0.3
    lo = analyse(models["single"], P0.replace(C_rot=b.crossings[0] * 0.9)).coefficients
    assert lo["a22"] < 0


def _kmu_border(params, lo=-0.2, hi=0.2):
    b = find_borders(get_model("single", params), params, "k_mu", lo, hi, "oscillatory")
    assert len(b.crossings) == 1 and b.directions == ("stabilising",)
    return b.crossings[0]


def test_fig_4_4a_border_is_a_straight_line():
    """Fig. 4.4(a): linear relationship between k_mu and d_rot on the border."""
    d_rot = np.linspace(1.0, 18.0, 7)
    k = np.array([_kmu_border(P0.replace(D=P0.D * d / P0.d_rot)) for d in d_rot])
    fit = np.polyfit(d_rot, k, 1)
    assert np.max(np.abs(np.polyval(fit, d_rot) - k)) < 1e-8 * np.ptp(k)
    assert fit[0] < 0  # more damping tolerates a more negative friction slope


@pytest.mark.parametrize(
    ("field", "base", "changed", "thesis"),
    [
        ("C_rot", 1.0, 1.3, "Fig. 4.4(b): stiffness stabilises"),
        ("a", 0.15, 0.12, "Fig. 4.4(d): small a stabilises"),
        ("mu_G", 0.3, 0.25, "Fig. 4.4(e): smaller mu_G stabilises"),
    ],
)
def test_fig_4_4_trends(field, base, changed, thesis):
    """The border k_mu* (stable for k_mu > k_mu*) moves down: more stable."""
    k0 = _kmu_border(P0.replace(**{field: base}))
    k1 = _kmu_border(P0.replace(**{field: changed}))
    assert k1 < k0, thesis


# --- root loci and maps --------------------------------------------------------------
def test_root_locus_tracks_are_continuous(models):
    loc = root_locus(models["double-parallel"], P0, "C_rot", np.linspace(0.5, 3.0, 60))
    assert loc.tracks.shape == (60, 6)
    assert np.all(loc.patterns == loc.patterns[0])  # each track keeps its pattern
    jumps = np.max(np.abs(np.diff(loc.tracks, axis=0)), axis=0)
    spread = np.abs(loc.tracks).max()
    assert np.all(jumps < 0.05 * spread)
    # imaginary parts keep their sign along each oscillatory track
    for j in range(6):
        im = loc.tracks[:, j].imag
        assert np.all(im >= -1e-9) or np.all(im <= 1e-9)


def test_map_matches_point_analysis(models):
    smap = stability_map(models["single"], P0, ("C_rot", np.linspace(0.5, 3, 9)),
                         ("k_mu", np.linspace(-0.1, 0.05, 7)))
    assert smap.max_re.shape == (7, 9) and smap.ok.all()
    rep = analyse(models["single"], P0.replace(C_rot=smap.x[3], k_mu=smap.y[2]))
    assert smap.max_re[2, 3] == pytest.approx(np.max(rep.eigen.values.real), rel=1e-9)
    assert smap.criteria["oscillatory"][2, 3] == pytest.approx(rep.criteria["oscillatory"],
                                                               rel=1e-9)
    assert 0 < smap.stable_fraction < 1


def test_labels_batch_mode_max_real(models):
    m = models["double-series"]
    ev = evaluate_grid(m, param_grid(P0, {"C_rot": [1.0]}))
    lab = label_eigenvalues_batch(ev.batch.A, m)
    assert lab.decoupled.all()
    assert lab.max_real("asymmetric")[0] > lab.max_real("symmetric")[0]


def test_block_coefficients_single_equal_thesis_matrix(models):
    """(4.3): A = [[0,1,0],[-a21,-a22,-a23],[-a31,0,-a33]]; the coefficients are read
    off the AD matrix and the criteria evaluate on them."""
    _, ss = linearize_at(models["single"], P0)
    c = block_coefficients(ss.A, ss.B, models["single"])["oscillatory"]
    A = np.array([[0, 1, 0], [-c["a21"], -c["a22"], -c["a23"]], [-c["a31"], 0, -c["a33"]]])
    np.testing.assert_allclose(A, ss.A, rtol=1e-14, atol=1e-14)
    assert monotone_criterion(c) > 0 > oscillatory_criterion(c)
    assert c["b3"] == pytest.approx(P0.N / (P0.R_el * P0.G + P0.N**2), rel=1e-12)  # (4.9)
    assert characteristic_polynomial(ss.A)[0] == 1.0


# --- bad input -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "err", "match"),
    [
        ({"param": "C_rot", "lo": 2.0, "hi": 1.0}, ParameterError, "LO < HI"),
        ({"param": "C_rot", "lo": float("nan"), "hi": 1.0}, ParameterError, "finite"),
        ({"param": "C_rot", "lo": -1.0, "hi": 1.0}, ParameterError, "allowed range"),
        ({"param": "bogus", "lo": 0.0, "hi": 1.0}, ParameterError, "unknown axis"),
        ({"param": "C_rot", "lo": 1.0, "hi": 2.0, "criterion": "wobbly"}, ModelError,
         "unknown; expected one of"),
        ({"param": "C_rot", "lo": 1.0, "hi": 2.0, "criterion": "mode:asym"}, ModelError,
         "has the modes"),
    ],
)
def test_bad_border_input(models, kwargs, err, match):
    with pytest.raises(err, match=match):
        find_borders(models["single"], P0, **kwargs)


def test_axis_the_model_lacks_is_an_error(models):
    with pytest.raises(ModelError, match="without lateral friction"):
        find_borders(models["single"], P0, "kappa", 0.1, 0.9, "oscillatory")


def test_bad_locus_and_map_input(models):
    with pytest.raises(ParameterError, match="at least two"):
        root_locus(models["single"], P0, "C_rot", [1.0])
    with pytest.raises(ParameterError, match="unknown axis"):
        stability_map(models["single"], P0, ("C_rotx", [1, 2]), ("k_mu", [0, 1]))
    with pytest.raises(ParameterError, match="must differ"):
        stability_map(models["single"], P0, ("k_mu", [0, 1]), ("k_mu", [0, 1]))
    with pytest.raises(ModelError, match="modes are oscillatory"):
        label_eigenvalues(np.eye(3), models["single"]).of("symmetric")


def test_tracking_bridges_failed_points():
    """A row without steady state (NaN) does not break the tracks after it."""
    from plant.rootlocus import track_eigenvalues

    t = np.linspace(0, 1, 5)
    vals = np.stack([np.array([-1 + 10j + t_, -1 - 10j + t_, -5 + 0j - t_]) for t_ in t])
    shuffled = vals.copy()
    shuffled[3] = shuffled[3][[2, 0, 1]]
    shuffled[4] = shuffled[4][[1, 2, 0]]
    shuffled[2] = np.nan
    tracks, _ = track_eigenvalues(shuffled)
    np.testing.assert_allclose(tracks[[0, 1, 3, 4]], vals[[0, 1, 3, 4]])


class _FourFrame:
    """Four levers with equal modal stiffness in every pattern (test frame)."""

    n_magnets = 4

    def matrices(self, p, convention):
        import casadi as ca

        from plant.mechanics import lever_damping, lever_inertia

        c, d = lever_damping(p, convention)
        I = lever_inertia(p)
        return ca.diag(ca.vertcat(I, I, I, I)), c * ca.DM.eye(4), d * ca.DM.eye(4)


def test_four_magnet_lever_patterns_and_batch(models):
    """docs/model_notes.md structural facts on a four-magnet lever model wired A+D, B+C: the
    linearisation splits into one quarter model per sign pattern; patterns where the
    series partners A, D move oppositely (sym2, asym2) are amplified like the double
    series model's asymmetric mode, the others equal the single magnet. The batch path
    works for 12 states too."""
    from plant.electrical import netlist_by_name
    from plant.lever import LeverOptions, build_lever_model

    m = build_lever_model("four-test", _FourFrame(), netlist_by_name("original"),
                          LeverOptions())
    _, ss = linearize_at(m, P0)
    lab = label_eigenvalues(ss.A, m)
    assert lab.method == "blocks" and lab.patterns == ("sym1", "sym2", "asym2", "asym1")
    single = analyse(models["single"], P0).eigen.of("oscillatory")
    series = analyse(models["double-series"], P0).eigen.of("asymmetric")
    for pat, ref in (("sym1", single), ("asym1", single), ("sym2", series),
                     ("asym2", series)):
        np.testing.assert_allclose(np.sort_complex(lab.of(pat)), np.sort_complex(ref),
                                   rtol=1e-9)
    g = param_grid(P0, {"C_rot": [1.0, 2.0]})
    res = evaluate_grid(m, g)
    np.testing.assert_allclose(res.batch.A[0], ss.A, rtol=1e-9, atol=1e-9)
    assert res.labels.decoupled.all()


# --- Hurwitz minors of large models (no overflow, signs exact) --------------------------
def _rhp_from_signs(sign) -> int:
    """Routh: #roots with Re > 0 = sign changes of 1, r_1 ... r_n, r_k = H_k / H_(k-1)."""
    s = np.r_[1, np.asarray(sign)]
    r = s[1:] * s[:-1]
    return int(np.sum(np.r_[1, r][1:] != np.r_[1, r][:-1]))


def test_hurwitz_minors_of_order_40_agree_with_roots():
    """Random order-40 polynomials (roots at 10..300 1/s, up to 3 kHz): every minor of a
    stable one is positive (float64 determinants get these signs wrong), and the Routh sign
    changes count the right-half-plane roots of unstable ones; from coefficients and from
    roots alike; H_k itself exceeds float64 beyond k = 13."""
    from plant.criteria import hurwitz_minors_exact

    rng = np.random.default_rng(40)
    for _ in range(4):
        re = -rng.uniform(10.0, 300.0, 25)
        w = rng.uniform(20.0, 3000.0, 15)
        roots = np.r_[re[:10], re[10:] + 1j * w, re[10:] - 1j * w]
        for k_unstable in (0, 1, 3):
            r = roots.copy()
            r[:k_unstable] *= -1  # k real roots to the right half-plane
            coeffs = np.real(np.poly(r))
            for hz in (hurwitz_minors_exact(roots=r), hurwitz_minors_exact(coeffs)):
                assert _rhp_from_signs(hz.sign) == k_unstable
                assert np.all(hz.sign > 0) == (k_unstable == 0)
            assert hurwitz_stable(coeffs) == (k_unstable == 0)
    hz = hurwitz_minors_exact(roots=roots)
    assert 0 < hz.finite_order < 40 and np.all(np.isinf(hz.values[hz.finite_order:]))
    # H_1 = a1 = -sum(roots) exactly
    assert hz.values[0] == pytest.approx(-np.sum(roots).real, rel=1e-12)


def test_eig_four_magnet_json_is_strict(capsys):
    """mtbctl eig on the 72-state four-magnet model: strict JSON (no Infinity/NaN), the
    minors beyond the float range are null with their sign and log10 magnitude kept, and
    the signs count the unstable eigenvalues (Routh)."""
    import json

    from mtbctl.cli import main

    try:
        main(["eig", "--model", "four-magnet", "--json"])
    except SystemExit as exc:
        assert exc.code in (0, None)
    text = capsys.readouterr().out
    assert "Infinity" not in text and "NaN" not in text
    d = json.loads(text)
    json.dumps(d, allow_nan=False)
    hz = d["hurwitz"]
    n = len(d["eigenvalues"])
    assert n == 72 and len(hz["sign"]) == len(hz["log10_abs"]) == n
    m = hz["finite_order"]
    assert 0 < m < n and hz["values"][m] is None and d["hurwitz_minors"][m] is None
    assert all(v is not None for v in hz["values"][:m]) and "exceed" in hz["note"]
    assert all(v is not None for v in hz["log10_abs"])
    n_rhp = sum(e["re"] > 0 for e in d["eigenvalues"])
    assert _rhp_from_signs(hz["sign"]) == n_rhp
    assert (n_rhp == 0) == d["stable"]
