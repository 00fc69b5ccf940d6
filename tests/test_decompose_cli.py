"""CLI tests of ``mtbctl decompose`` (the function behind ``eig --decompose``)."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from mtbctl.cli import app

runner = CliRunner()


def test_decompose_json_design3_keeps_symmetric_modes_of_original():
    out = {}
    for design in ("original", "d3", "parallel"):
        r = runner.invoke(app, ["decompose", "--model", "four-magnet-lever", "--design", design,
                                "--speed-kmh", "20", "--json"])
        assert r.exit_code == 0, r.output
        out[design] = json.loads(r.output)
        assert out[design]["reproduces_full"] is True
        assert out[design]["coupling"] < 1e-12
        assert list(out[design]["patterns"]) == ["asym1", "sym1", "asym2", "sym2"]
    for name in ("sym1", "sym2"):  # left/right symmetric: wiring-independent (DESIGN.md §6)
        for e3, e0 in zip(out["d3"]["patterns"][name]["eigenvalues"],
                          out["original"]["patterns"][name]["eigenvalues"], strict=True):
            assert abs(complex(e3["re"], e3["im"]) - complex(e0["re"], e0["im"])) <= 1e-9 * abs(
                complex(e0["re"], e0["im"]))
    a = out["d3"]["patterns"]["asym2"]["max_re"]
    b = out["parallel"]["patterns"]["asym2"]["max_re"]
    assert abs(a - b) <= 1e-9 * abs(b)
    assert out["d3"]["patterns"]["asym2"]["max_re"] < out["original"]["patterns"]["asym2"][
        "max_re"]


def test_decompose_table_plot_and_errors(tmp_path):
    png = tmp_path / "eig.png"
    r = runner.invoke(app, ["decompose", "-m", "double-series", "--preset", "thesis-ch4",
                            "--plot", str(png)])
    assert r.exit_code == 0, r.output
    assert "asym" in r.output and png.stat().st_size > 1000
    r = runner.invoke(app, ["decompose", "--design", "d7"])
    assert r.exit_code != 0


def test_eig_decompose_flag_adds_the_decomposition():
    r = runner.invoke(app, ["eig", "--model", "four-magnet-lever", "--preset",
                            "thesis-ch5-lever4", "--speed-kmh", "20", "--decompose", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    dec = d["decomposition"]
    assert dec["reproduces_full"] is True
    # the generic labelling (plant.eigen) and the decomposition agree on every pattern
    for name, pat in dec["patterns"].items():
        labelled = [e["re"] for e in d["eigenvalues"] if e["label"] == name]
        assert labelled and abs(max(labelled) - pat["max_re"]) <= 1e-9 * abs(pat["max_re"])
