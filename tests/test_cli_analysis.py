"""CLI of the stability analysis: JSON parses and equals the Python API; errors exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from mtbctl.cli import app, main
from plant.borders import find_borders
from plant.maps import stability_map
from plant.models import get_model
from plant.params import BrakeParams
from plant.rootlocus import root_locus
from plant.stability import analyse

runner = CliRunner()


def _json(args):
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


@pytest.mark.parametrize("model", ["single", "double-series", "double-parallel"])
def test_eig_json_matches_api(model):
    sets = ["C_rot=1.3", "a=0.12", "k_mu=-0.015"]  # a held-out parameter set via --set
    d = _json(["eig", "--model", model, "--json", *[a for s in sets for a in ("--set", s)]])
    params = BrakeParams().with_overrides(sets)
    ref = analyse(get_model(model, params), params).as_dict()
    assert set(d) >= {"steady_state", "eigenvalues", "coefficients", "criteria", "stable"}
    assert set(d["criteria"]) == {"monotone", "oscillatory"}
    assert {"a21", "a22", "a23", "a31", "a33", "b3"} <= set(d["coefficients"])
    assert ("e" in d["coefficients"]) == model.startswith("double")
    for e, r in zip(d["eigenvalues"], ref["eigenvalues"]):
        assert set(e) >= {"re", "im", "freq_hz", "label"}
        assert e["label"] == r["label"]
        assert e["re"] == pytest.approx(r["re"], rel=1e-12, abs=1e-12)
        assert e["im"] == pytest.approx(r["im"], rel=1e-12, abs=1e-12)
    assert d["stable"] == ref["stable"]
    for k, v in ref["steady_state"].items():
        assert d["steady_state"][k] == pytest.approx(v, rel=1e-12, abs=1e-18)


def test_eig_table_and_plot(tmp_path):
    png = tmp_path / "roots.png"
    res = runner.invoke(app, ["eig", "--plot", str(png)])
    assert res.exit_code == 0, res.output
    assert "oscillatory" in res.stdout and "stable" in res.stdout
    assert png.stat().st_size > 1000


def test_boundary_json_matches_api(tmp_path):
    d = _json(["boundary", "--param", "C_rot", "--range", "0.5", "3", "--criterion",
               "mode:asymmetric", "--model", "double-series", "--json",
               "--plot", str(tmp_path / "b.png")])
    p = BrakeParams()
    ref = find_borders(get_model("double-series", p), p, "C_rot", 0.5, 3.0, "mode:asymmetric")
    assert d["crossings"] == pytest.approx(list(ref.crossings), rel=1e-12)
    assert d["crossings"][0] == pytest.approx(2.38, rel=0.05)  # Fig. 4.16(d)
    assert (tmp_path / "b.png").exists()


def test_boundary_negative_range_and_criteria():
    d = _json(["boundary", "--param", "k_mu", "--range", "-0.1", "0.05", "--json"])
    assert len(d["crossings"]) == 1 and d["directions"] == ["stabilising"]
    d = _json(["boundary", "--param", "C_rot", "--range", "0.05", "3", "--criterion", "a22",
               "--json"])
    assert d["crossings"][0] == pytest.approx(0.156, abs=0.005)  # docs/model_notes.md, not 0.62


def test_rootlocus_json_matches_api():
    d = _json(["rootlocus", "--param", "cx_ratio", "--range", "0.5", "2", "--n", "11",
               "--model", "double-series", "--json"])
    p = BrakeParams()
    ref = root_locus(get_model("double-series", p), p, "cx_ratio", np.linspace(0.5, 2, 11))
    assert len(d["tracks"]) == 6
    for t, j in zip(d["tracks"], range(6)):
        np.testing.assert_allclose(t["re"], ref.tracks[:, j].real, rtol=1e-12)
        assert t["pattern"] == ref.patterns[0, j]


def test_map_json_csv_plot(tmp_path):
    d = _json(["map", "--x", "d_rot", "--x-range", "0", "20", "--nx", "6", "--ny", "5",
               "--json", "--plot", str(tmp_path / "m.png"), "--out", str(tmp_path)])
    p = BrakeParams()
    ref = stability_map(get_model("single", p), p, ("d_rot", np.linspace(0, 20, 6)),
                        ("k_mu", np.linspace(-0.1, 0.05, 5)))
    np.testing.assert_allclose(np.array(d["max_re"]), ref.max_re, rtol=1e-12)
    assert (tmp_path / "m.png").exists()
    lines = (tmp_path / "map.csv").read_text().splitlines()
    assert lines[0] == "x,y,max_re,stable" and len(lines) == 31


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["boundary", "--param", "nope", "--range", "0", "1"], "unknown axis"),
        (["boundary", "--param", "C_rot", "--range", "2", "1"], "LO < HI"),
        (["boundary", "--param", "C_rot", "--range", "1", "2", "--criterion", "x"],
         "unknown"),
        (["eig", "--set", "C_rot=-1"], "outside its allowed range"),
        (["eig", "--set", "C_rot=nan"], "outside its allowed range"),
        (["eig", "--set", "bogus=1"], "valid names are"),
        (["eig", "--model", "triple"], "unknown"),
        (["map", "--x", "C_rot", "--x-range", "3", "1"], "LO < HI"),
        (["rootlocus", "--param", "C_rot", "--range", "1", "2", "--n", "1"], ">= 2"),
    ],
)
def test_bad_input_exits_2_with_a_clear_message(args, message, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    assert message in " ".join(capsys.readouterr().err.split())


@pytest.mark.slow
def test_demo_writes_its_files(tmp_path):
    res = runner.invoke(app, ["demo", "--out", str(tmp_path), "--resolution", "0.15",
                              "--quiet"])
    assert res.exit_code == 0, res.output
    report = (tmp_path / "report.md").read_text()
    for fig in ("fig4_1_roots.png", "fig4_2_criteria.png", "fig4_3_coefficients.png",
                "fig4_4a_map_d_rot.png", "fig4_4e_map_mu_G.png",
                "fig4_14_double-series.png", "fig4_16_double_criteria.png"):
        assert (tmp_path / fig).stat().st_size > 1000
        assert fig in report
    # the borders in the report's data, not the thesis numbers printed beside them:
    # (4.17) and the parallel pairs at C_rot = 1.5678 (docs/model_notes.md: 1.57 vs the
    # printed 1.64), the series asymmetric pair at 2.4070931 (tests/test_stability.py)
    for csv, col, border in (("fig4_2.csv", "oscillatory_4_17", 1.5678132541786525),
                             ("fig4_16.csv", "re_asym_parallel", 1.5678132541786525),
                             ("fig4_16.csv", "re_asym_series", 2.4070931450105117)):
        zeros, dx = _zero_crossings(tmp_path / csv, col)
        assert any(abs(z - border) < dx for z in zeros), (csv, col, zeros)
        assert f"{border:.4f}" in report
    assert not list(tmp_path.glob(".*"))  # no temporary files left behind


def _zero_crossings(path, col):
    """Sign changes of column ``col`` over C_rot (linear interpolation) and the grid step."""
    import csv

    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    x = np.array([float(r["C_rot"]) for r in rows])
    y = np.array([float(r[col]) for r in rows])
    k = np.nonzero(np.sign(y[:-1]) * np.sign(y[1:]) < 0)[0]
    return [x[i] - y[i] * (x[i + 1] - x[i]) / (y[i + 1] - y[i]) for i in k], float(
        np.max(np.diff(x)))


def test_out_writes_the_json_documents(tmp_path):
    d = _json(["eig", "--json", "--out", str(tmp_path)])
    assert json.loads((tmp_path / "eig.json").read_text()) == d
    runner.invoke(app, ["boundary", "--param", "C_rot", "--range", "1", "2", "--out",
                        str(tmp_path)])
    b = json.loads((tmp_path / "boundary.json").read_text())
    assert b["crossings"][0] == pytest.approx(1.5678, abs=1e-3)  # (4.17), docs/model_notes.md


def test_version_option():
    from importlib.metadata import version

    import mtbctl
    from mtbctl.cli import app

    out = CliRunner().invoke(app, ["--version"])
    assert out.exit_code == 0 and out.output.strip() == f"mtbctl {mtbctl.__version__}"
    assert version("mtbctl") == mtbctl.__version__
