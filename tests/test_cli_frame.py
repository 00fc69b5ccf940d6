"""The frame commands of the CLI (mtbctl/commands/frame.py): contacts, modes, designs."""

from __future__ import annotations

import numpy as np
import pytest

from plant.frame.geometry import CONTACT_POINTS


def test_contacts_and_modes_json():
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


@pytest.mark.slow
def test_designs_map(tmp_path):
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
