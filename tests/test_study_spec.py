"""Study files: validation errors name key and line, grid expansion, seeds and the hash."""

from __future__ import annotations

import numpy as np
import pytest

from mtbctl.study.errors import StudyError
from mtbctl.study.spec import parse_study, point_seed
from mtbctl.study.toml_lines import key_lines

GOOD = """\
[study]
name = "t"
models = ["single"]
analyses = ["eig"]
seed = 7
chunk_size = 4

[params]
D = 0.025

[grid.C_rot]
range = [1.0, 2.0]
n = 3

[grid]
k_mu = [-0.02, -0.01]
"""


def _err(text: str) -> StudyError:
    with pytest.raises(StudyError) as info:
        parse_study(text, "bad.toml")
    return info.value


def test_good_study_expands_row_major():
    s = parse_study(GOOD, "good.toml")
    assert s.n_points == 6 and s.n_chunks == 2
    pts = s.points()
    assert [p.point_id for p in pts] == list(range(6))
    # last axis fastest: (C_rot, k_mu) = (1, -0.02), (1, -0.01), (1.5, -0.02) ...
    assert [(p.axes["C_rot"], p.axes["k_mu"]) for p in pts[:3]] == [
        (1.0, -0.02), (1.0, -0.01), (1.5, -0.02)]
    assert pts[2].params["C_rot"] == 1.5 and pts[2].params["k_mu"] == -0.02
    assert pts[2].params["D"] == 0.025
    assert [p.chunk_id for p in pts] == [0, 0, 0, 0, 1, 1]
    assert pts[3].seed == point_seed(7, 3)
    assert len({p.seed for p in pts}) == 6


def test_hash_ignores_comments_but_not_values():
    h = parse_study(GOOD).hash
    assert parse_study("# a comment\n" + GOOD.replace("n = 3", "n = 3  # three")).hash == h
    assert parse_study(GOOD.replace("n = 3", "n = 4")).hash != h
    assert parse_study(GOOD.replace("seed = 7", "seed = 8")).hash != h
    assert parse_study(GOOD.replace("D = 0.025", "D = 0.03")).hash != h


def test_step_log_and_random_axes():
    text = GOOD.replace("n = 3", "step = 0.25").replace(
        "k_mu = [-0.02, -0.01]", "")
    text += '[grid.G]\nrange = [1000.0, 4000.0]\nn = 3\nscale = "log"\n'
    text += '[grid.mu_G]\nrandom = "uniform"\nlow = 0.25\nhigh = 0.35\nn = 5\n'
    s = parse_study(text)
    axes = {a.name: a.values for a in s.axes}
    np.testing.assert_allclose(axes["C_rot"], [1.0, 1.25, 1.5, 1.75, 2.0])
    np.testing.assert_allclose(axes["G"], [1000.0, 2000.0, 4000.0])
    mu = np.array(axes["mu_G"])
    assert mu.shape == (5,) and np.all((mu >= 0.25) & (mu < 0.35))
    assert parse_study(text).axes[2].values == s.axes[2].values        # same seed
    other = parse_study(text.replace("seed = 7", "seed = 8")).axes[2].values
    assert other != s.axes[2].values


def test_speed_and_mu_level_edge_axes():
    text = GOOD.replace("k_mu = [-0.02, -0.01]", 'speed_kmh = [10.0, 20.0]\nmu_level = ["high"]')
    p = parse_study(text).points()[1]
    assert p.params["v"] == pytest.approx(20.0 / 3.6)
    assert p.params["mu_level"] == "high"
    # linear law: mu_G and k_mu from the fit (2.3) at the speed (as --mu-level)
    from plant.friction import mu_fit, mu_fit_slope

    assert p.params["mu_G"] == pytest.approx(float(mu_fit(20.0 / 3.6, "high")))
    assert p.params["k_mu"] == pytest.approx(float(mu_fit_slope(20.0 / 3.6, "high")))


def test_key_lines_tables_dotted_and_inline():
    lines = key_lines('[a]\nx = 1\n[b.c]\ny.z = 2\nw = { p = 1, q = 2 }\n')
    assert lines[("a", "x")] == 2
    assert lines[("b", "c", "y", "z")] == 4
    assert lines[("b", "c", "w", "q")] == 5


@pytest.mark.parametrize(("edit", "key", "line", "words"), [
    (("seed = 7", "seed = 7\ncolour = 1"), "study.colour", 6, ["unknown key", "chunk_size"]),
    (("[params]", "[paramz]"), "paramz", 8, ["unknown key", "grid"]),
    (("n = 3", "n = 0"), "grid.C_rot.n", 13, ["empty"]),
    (("n = 3", "n = 3\nstep = 0.1"), "grid.C_rot.range", 12, ["n or step"]),
    (('models = ["single"]', 'models = ["single"]\ndesigns = ["d7"]'), "study.designs", 4,
     ["'d7' is unknown", "original", "d1", "d3"]),
    (('models = ["single"]', 'models = ["sngle"]'), "study.models", 3,
     ["'sngle'", "double-series"]),
    (('analyses = ["eig"]', 'analyses = ["eigen"]'), "study.analyses", 4,
     ["'eigen'", "steady_state"]),
    (("D = 0.025", "DD = 0.025"), "params.DD", 9, ["unknown parameter", "C_rot"]),
    (("k_mu = [-0.02, -0.01]", "k_muu = [-0.02]"), "grid.k_muu", 16,
     ["unknown parameter", "speed_kmh"]),
    (("k_mu = [-0.02, -0.01]", "k_mu = []"), "grid.k_mu", 16, ["empty"]),
    (("range = [1.0, 2.0]", "range = [1.0, 2.0]\nstart = 3"), "grid.C_rot.start", 13,
     ["unknown key", "range"]),
    (("range = [1.0, 2.0]", "range = [-1.0, 2.0]"), "grid.C_rot", 11,
     ["C_rot", "allowed range"]),
])
def test_bad_files_name_key_and_line(edit, key, line, words):
    err = _err(GOOD.replace(*edit))
    assert err.key == key
    assert err.line == line
    text = str(err)
    assert text.startswith(f"bad.toml:{line}: key {key!r}")
    for w in words:
        assert w in text


def test_empty_grid_and_design_without_variants():
    err = _err(GOOD.split("[grid.C_rot]")[0] + "[grid]\n")
    assert err.key == "grid" and err.line == 11 and "empty" in str(err)
    # the chapter-3 lever models have no design variants: refused at the designs line
    err = _err(GOOD.replace('models = ["single"]', 'models = ["single"]\ndesigns = ["d1"]'))
    assert err.key == "study.designs" and err.line == 4 and "no design variants" in str(err)


def test_not_toml_reports_line():
    err = _err(GOOD.replace("n = 3", "n = = 3"))
    assert err.line == 13 and "not valid TOML" in str(err)


def test_unknown_analysis_option_and_output():
    text = GOOD + '\n[options.eig]\nreal_mode = true\n'
    err = _err(text)
    assert err.key == "options.eig.real_mode" and err.line == 19 and "real_modes" in str(err)
    text = GOOD.replace('analyses = ["eig"]', 'analyses = ["steady_state"]')
    err = _err(text + '\n[options.steady_state]\noutputs = ["F_X"]\n')
    assert err.key == "options.steady_state" and err.line == 18
    assert "'F_X'" in str(err) and "F_B" in str(err)


@pytest.mark.parametrize(("kind", "loader"), [
    ("study", "mtbctl.study.spec:load_study"),
    ("envelope", "mtbctl.envelope.spec:load_envelope"),
])
def test_spec_files_fail_alike(kind, loader, tmp_path):
    """Both spec formats read and parse through mtbctl.study.toml_spec: same messages."""
    import importlib

    from mtbctl.study.errors import StudyError

    mod, fn = loader.split(":")
    load = getattr(importlib.import_module(mod), fn)
    with pytest.raises(StudyError, match=f"{kind} file does not exist"):
        load(tmp_path / "missing.toml")
    with pytest.raises(StudyError, match=f"is a folder; expected a {kind} file"):
        load(tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text("[a]\nx = 1\n\ny = = 2\n")
    with pytest.raises(StudyError, match="not valid TOML") as err:
        load(bad)
    assert err.value.line == 4 and err.value.path is not None
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00x")
    with pytest.raises(StudyError, match="not a text"):
        load(binary)
