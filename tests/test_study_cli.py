"""``mtbctl study`` commands: stable JSON keys, typed errors -> exit 2 with key and line."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from mtbctl.cli import app

STUDY = """\
[study]
name = "cli"
models = ["single"]
analyses = ["eig", "steady_state"]
chunk_size = 3

[grid.C_rot]
range = [1.0, 2.0]
n = 5
"""

runner = CliRunner()


def _json(args):
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


def test_check_run_status_report_json(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(STUDY)
    out = tmp_path / "out"
    d = _json(["study", "check", str(f), "--json"])
    assert set(d) == {"name", "study_hash", "n_points", "n_chunks", "axes", "combos"}
    assert d["n_points"] == 5 and d["n_chunks"] == 2 and d["axes"] == {"C_rot": 5}
    d = _json(["study", "run", str(f), "--out", str(out), "--workers", "0", "--quiet",
               "--json"])
    assert {"out_dir", "study_hash", "run_id", "n_points", "n_chunks", "computed_points",
            "computed_chunks", "skipped_chunks", "failed_points", "executor",
            "report"} <= set(d)
    assert d["computed_points"] == 5 and d["failed_points"] == 0
    d = _json(["study", "status", str(out), "--json"])
    assert d["stored_points"] == d["n_points"] == 5 and d["problems"] == []
    assert [r["status"] for r in d["runs"]] == ["finished"]
    d = _json(["study", "report", str(out), "--json"])
    assert set(d) == {"markdown", "html", "csv"}
    d = _json(["study", "analyses", "--json"])
    assert {"eig", "steady_state", "braking", "limit_cycle"} <= set(d)


def test_bad_file_exits_2_naming_key_and_line(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(STUDY.replace("n = 5", "n = 5\nnn = 3"))
    res = runner.invoke(app, ["study", "check", str(f)])
    assert res.exit_code == 2
    text = res.output                       # printed without hard wraps (soft_wrap)
    assert "bad.toml:10: key 'grid.C_rot.nn': unknown key 'nn'" in text


def test_report_of_missing_folder_exits_2(tmp_path):
    res = runner.invoke(app, ["study", "report", str(tmp_path / "nothing")])
    assert res.exit_code == 2 and "not a study folder" in " ".join(res.output.split())
