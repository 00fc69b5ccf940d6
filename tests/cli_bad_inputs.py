"""The table of bad command-line inputs shared by the CLI test and the probe script.

Each case is ``(command, argv, needles)``: ``argv`` may hold ``{name}`` placeholders that
:func:`make_files` fills with paths to broken files; every string of ``needles`` must
appear in the error output (it names the option or field and the value or path).
"""

from __future__ import annotations

import json
import sqlite3
import zipfile
from pathlib import Path

__all__ = ["CASES", "make_files"]

_POLICY = {
    "format": "mtbctl-policy", "format_version": 1,
    "activations": ["tanh", "tanh", "identity"], "post": "clip",
    "obs_eps": 1e-8, "obs_clip": 10.0, "layers": [[4, 3], [4, 4], [1, 4]],
    "meta": {"algo": "PPO", "env_id": "mtb/SingleVoltage-v0", "env_kwargs": {}},
}


def _policy(folder: Path, **changes) -> Path:
    import numpy as np

    folder.mkdir()
    doc = {**_POLICY, **changes}
    (folder / "policy.json").write_text(json.dumps(doc))
    arrays = {}
    for k, (n_out, n_in) in enumerate(_POLICY["layers"]):
        arrays[f"W{k}"] = np.zeros((n_out, n_in))
        arrays[f"b{k}"] = np.zeros(n_out)
    arrays["low"], arrays["high"] = np.array([-1.0]), np.array([1.0])
    np.savez(folder / "policy.npz", **arrays)
    return folder / "policy.json"


def make_files(tmp: Path) -> dict[str, str]:
    """Broken inputs under ``tmp``; returns placeholder name -> path."""
    tmp = Path(tmp)
    f: dict[str, Path] = {}
    f["missing"] = tmp / "no-such-file.toml"
    f["dir"] = tmp / "a-folder"
    f["dir"].mkdir()
    f["file"] = tmp / "plain.txt"
    f["file"].write_text("not a folder\n")
    f["under_file"] = f["file"] / "sub" / "out.png"
    f["bad_toml"] = tmp / "broken.toml"
    f["bad_toml"].write_text("C_rot = [1,\n")
    f["toml_type"] = tmp / "typed.toml"
    f["toml_type"].write_text('C_rot = "stiff"\n')
    f["toml_unknown"] = tmp / "unknown.toml"
    f["toml_unknown"].write_text("no_such_param = 1.0\n")
    f["bad_json"] = tmp / "broken.json"
    f["bad_json"].write_text('{"kind": "state_feedback", ')
    f["json_list"] = tmp / "list.json"
    f["json_list"].write_text("[1, 2, 3]\n")
    f["json_shape"] = tmp / "shape.json"
    f["json_shape"].write_text('{"kind": "state_feedback", "K": "abc"}\n')
    f["bad_csv"] = tmp / "profile.csv"
    f["bad_csv"].write_text("t,v\nzero,sixty\n")
    f["csv_nan"] = tmp / "profile_nan.csv"
    f["csv_nan"].write_text("0,60\n1,nan\n2,0\n")
    f["zip_broken"] = tmp / "model.zip"
    f["zip_broken"].write_bytes(b"PK\x03\x04 not really a zip")
    f["zip_foreign"] = tmp / "foreign.zip"
    with zipfile.ZipFile(f["zip_foreign"], "w") as z:
        z.writestr("readme.txt", "hello")
    f["zip_sac"] = tmp / "sac_model.zip"
    with zipfile.ZipFile(f["zip_sac"], "w") as z:
        z.writestr("data", json.dumps({"policy_class": {
            "__module__": "stable_baselines3.sac.policies"}}))
    f["policy_acts"] = _policy(tmp / "pol_acts", activations=["tanh", "identity"])
    f["policy_post"] = _policy(tmp / "pol_post", post="sigmoid")
    f["policy_format"] = _policy(tmp / "pol_format", format="something-else")
    f["env_neg"] = tmp / "env_neg.toml"
    f["env_neg"].write_text('[envelope]\nname = "e"\n[constraints]\nmargin = -1.0\n')
    f["env_nan"] = tmp / "env_nan.toml"
    f["env_nan"].write_text('[envelope]\nname = "e"\nspeed_kmh = [20.0, nan]\n')
    corrupt = tmp / "corrupt_study"
    corrupt.mkdir()
    (corrupt / "study.sqlite").write_bytes(b"this is not a database" * 20)
    f["corrupt_store"] = corrupt
    foreign = tmp / "foreign_study"
    foreign.mkdir()
    con = sqlite3.connect(foreign / "study.sqlite")
    con.execute("CREATE TABLE music (title TEXT)")
    con.commit()
    con.close()
    f["foreign_store"] = foreign
    f["empty_dir"] = tmp / "empty_study"
    f["empty_dir"].mkdir()
    study = """[study]
name = "{name}"
preset = "thesis-ch4"
models = ["single"]
analyses = [{analyses}]
{extra}
[grid]
C_rot = [1.0, 1.2]
"""
    for key, name, analyses, extra in (
        ("study_dotdot", "../../escaped", '"eig"', ""),
        ("study_abs", str(tmp / "absolute"), '"eig"', ""),
        ("study_slash", "a/b", '"eig"', ""),
        ("study_nan", "nan_study", '"limit_cycle"', "[options.limit_cycle]\nt_end = nan\n"),
        ("study_neg", "neg_study", '"limit_cycle"', "[options.limit_cycle]\nt_end = -1.0\n"),
        ("study_ok", "ok_study", '"eig"', ""),
    ):
        p = tmp / f"{key}.toml"
        p.write_text(study.format(name=name, analyses=analyses, extra=extra))
        f[key] = p
    return {k: str(v) for k, v in f.items()}


# fmt: off
CASES: list[tuple[str, list[str], tuple[str, ...]]] = [
    # params
    ("params", ["--set", "C_rot=nan"], ("C_rot", "nan")),
    ("params", ["--set", "no_such=1"], ("no_such",)),
    ("params", ["--set", "C_rot"], ("C_rot",)),
    ("params", ["--set", "C_rot=-1"], ("C_rot", "-1")),
    ("params", ["--config", "{bad_toml}"], ("broken.toml",)),
    ("params", ["--config", "{missing}"], ("no-such-file.toml",)),
    ("params", ["--config", "{dir}"], ("a-folder",)),
    ("params", ["--config", "{toml_type}"], ("C_rot", "stiff")),
    ("params", ["--config", "{toml_unknown}"], ("no_such_param",)),
    ("params", ["--speed-kmh", "-5"], ("--speed-kmh", "-5")),
    ("params", ["--speed-kmh", "inf"], ("--speed-kmh", "inf")),
    ("params", ["--mu-level", "sticky"], ("--mu-level", "sticky")),
    ("params", ["--preset", "nope"], ("--preset", "nope")),
    ("params", ["--model", "nope"], ("--model", "nope")),
    # eig
    ("eig", ["--model", "nope"], ("--model", "nope")),
    ("eig", ["--design", "nope"], ("--design", "nope")),
    ("eig", ["--speed-kmh", "nan"], ("--speed-kmh", "nan")),
    ("eig", ["--set", "m_M=0"], ("m_M", "0")),
    ("eig", ["--out", "{file}"], ("--out", "plain.txt")),
    ("eig", ["--plot", "{dir}"], ("--plot", "a-folder")),
    ("eig", ["--plot", "{under_file}"], ("--plot", "plain.txt")),
    ("eig", ["--plot", "eig.txt"], ("--plot", "eig.txt", ".png")),
    ("brake", ["--plot", "run.csv"], ("--plot", "run.csv", ".svg")),
    # boundary
    ("boundary", ["--param", "C_rot", "--range", "1", "2", "--n-scan", "0"], ("--n-scan", "0")),
    ("boundary", ["--param", "C_rot", "--range", "1", "nan"], ("--range", "nan")),
    ("boundary", ["--param", "C_rot", "--range", "2", "1"], ("--range", "2")),
    ("boundary", ["--param", "nope", "--range", "0", "1"], ("--param", "nope")),
    ("boundary", ["--param", "C_rot", "--range", "1", "2", "-c", "nope"], ("--criterion", "nope")),
    ("boundary", ["--param", "e_z", "--range", "0", "0.001", "--model", "four-magnet"],
     ("--criterion", "oscillatory", "max-re")),
    ("boundary", ["--param", "C_rot", "--range", "1", "2", "--n-scan", "5", "--plot", "{dir}"],
     ("--plot", "a-folder")),
    # rootlocus
    ("rootlocus", ["--param", "C_rot", "--range", "1", "2", "--n", "0"], ("--n", "0")),
    ("rootlocus", ["--param", "C_rot", "--range", "-inf", "2"], ("--range", "inf")),
    ("rootlocus", ["--param", "nope", "--range", "1", "2", "--n", "3"], ("--param", "nope")),
    ("rootlocus", ["--param", "C_rot", "--range", "2", "1"], ("--range", "2")),
    ("rootlocus", ["--param", "C_rot", "--range", "1", "2", "--n", "3", "--out", "{file}"],
     ("--out", "plain.txt")),
    ("rootlocus", ["--param", "C_rot", "--range", "1", "2", "--n", "100000000"],
     ("--n", "100000000")),
    # map
    ("map", ["--x", "C_rot", "--x-range", "1", "2", "--nx", "100000", "--ny", "100000"],
     ("--nx", "100000", "GB")),
    ("map", ["--x", "C_rot", "--x-range", "1", "2", "--nx", "0"], ("--nx", "0")),
    ("map", ["--x", "C_rot", "--x-range", "nan", "2"], ("--x-range", "nan")),
    ("map", ["--x", "nope", "--x-range", "1", "2", "--nx", "3", "--ny", "3"], ("nope",)),
    ("map", ["--x", "C_rot", "--x-range", "1", "2", "--y-range", "1", "0"], ("--y-range", "1")),
    ("map", ["--x", "C_rot", "--x-range", "1", "2", "--nx", "3", "--ny", "3", "--plot", "{dir}"],
     ("--plot", "a-folder")),
    ("map", ["--x", "C_rot", "--x-range", "1", "2", "--nx", "3", "--ny", "3", "--out",
             "{file}"], ("--out", "plain.txt")),
    # demo
    ("demo", ["--resolution", "inf"], ("--resolution", "inf")),
    ("demo", ["--resolution", "0"], ("--resolution", "0")),
    ("demo", ["--resolution", "nan"], ("--resolution", "nan")),
    ("demo", ["--section", "nope"], ("--section", "nope")),
    ("demo", ["--out", "{file}"], ("--out", "plain.txt")),
    ("demo", ["--set", "C_rot=nan"], ("C_rot", "nan")),
    # reproduce
    ("reproduce", ["--resolution", "inf"], ("--resolution", "inf")),
    ("reproduce", ["--resolution", "-1"], ("--resolution", "-1")),
    ("reproduce", ["--section", "nope"], ("--section", "nope")),
    ("reproduce", ["--out", "{file}"], ("--out", "plain.txt")),
    ("reproduce", ["--config", "{bad_toml}"], ("broken.toml",)),
    # decompose
    ("decompose", ["--model", "nope"], ("--model", "nope")),
    ("decompose", ["--model", "double-series", "--plot", "{dir}"], ("--plot", "a-folder")),
    ("decompose", ["--model", "double-series", "--speed-kmh", "-1"], ("--speed-kmh", "-1")),
    ("decompose", ["--model", "double-series", "--set", "nope=1"], ("nope",)),
    ("decompose", ["--model", "double-series", "--config", "{missing}"], ("no-such-file",)),
    # simulate
    ("simulate", ["--t-end", "inf"], ("--t-end", "inf")),
    ("simulate", ["--t-end", "0"], ("--t-end", "0")),
    ("simulate", ["--dt-out", "nan"], ("--dt-out", "nan")),
    ("simulate", ["--dt-out", "0"], ("--dt-out", "0")),
    ("simulate", ["--rtol", "0"], ("--rtol", "0")),
    ("simulate", ["--method", "euler"], ("--method", "euler")),
    ("simulate", ["--step-time", "-1"], ("--step-time", "-1")),
    ("simulate", ["--t-end", "1e6", "--dt-out", "1e-6"], ("--dt-out", "GB")),
    ("simulate", ["--t-end", "0.01", "--out", "{file}"], ("--out", "plain.txt")),
    # brake
    ("brake", ["--v0-kmh", "-10"], ("--v0-kmh", "-10")),
    ("brake", ["--v0-kmh", "nan"], ("--v0-kmh", "nan")),
    ("brake", ["--decel", "0"], ("--decel", "0")),
    ("brake", ["--profile", "{missing}"], ("--profile", "no-such-file")),
    ("brake", ["--profile", "{bad_csv}"], ("--profile", "profile.csv")),
    ("brake", ["--profile", "{csv_nan}"], ("--profile", "nan")),
    ("brake", ["--rtol", "nan"], ("--rtol", "nan")),
    ("brake", ["--t-on", "inf"], ("--t-on", "inf")),
    # limitcycle
    ("limitcycle", ["--t-end", "nan"], ("--t-end", "nan")),
    ("limitcycle", ["--t-end", "0"], ("--t-end", "0")),
    ("limitcycle", ["--rtol", "-1"], ("--rtol", "-1")),
    ("limitcycle", ["--model", "nope"], ("--model", "nope")),
    ("limitcycle", ["--out", "{file}"], ("--out", "plain.txt")),
    ("limitcycle", ["--speed-kmh", "inf"], ("--speed-kmh", "inf")),
    ("limitcycle", ["--model", "four-magnet"], ("four-magnet", "modes --sweep")),
    # energy
    ("energy", ["--t-end", "inf"], ("--t-end", "inf")),
    ("energy", ["--t-end", "-1"], ("--t-end", "-1")),
    ("energy", ["--design", "nope"], ("--design", "nope")),
    ("energy", ["--plot", "{dir}"], ("--plot", "a-folder")),
    ("energy", ["--set", "C_rot=abc"], ("C_rot", "abc")),
    # hopf
    ("hopf", ["--n-scan", "0"], ("--n-scan", "0")),
    ("hopf", ["--n-branch", "-1"], ("--n-branch", "-1")),
    ("hopf", ["--range", "2", "1"], ("--range", "2")),
    ("hopf", ["--range", "nan", "2"], ("--range", "nan")),
    ("hopf", ["--param", "nope"], ("--param", "nope")),
    ("hopf", ["--amplitude-of", "nope", "--n-scan", "5", "--n-branch", "0"],
     ("--amplitude-of", "nope")),
    # design
    ("design", ["nope"], ("nope",)),
    ("design", ["lqr", "--sample-time", "-1"], ("--sample-time", "-1")),
    ("design", ["lqr", "--sample-time", "nan"], ("--sample-time", "nan")),
    ("design", ["lqr", "--rel", "0"], ("--rel", "0")),
    ("design", ["lqr", "--inputs", "nope"], ("--inputs", "nope")),
    ("design", ["lqr", "--model", "four-magnet-lever", "--actuation", "pressure-individual"],
     ("no voltage inputs", "u_cmd*", "p_cmd_a")),
    ("design", ["lqg", "--measure", "nope"], ("--measure", "nope")),
    ("design", ["lqr", "--out", "{dir}"], ("--out", "a-folder")),
    # evaluate
    ("evaluate", [], ("--controller",)),
    ("evaluate", ["-c", "nope"], ("--controller", "nope")),
    ("evaluate", ["-c", "none", "--scenario", "nope"], ("--scenario", "nope")),
    ("evaluate", ["-c", "none", "--sample-time", "nan"], ("--sample-time", "nan")),
    ("evaluate", ["-c", "none", "--seed", "-1"], ("--seed", "-1")),
    ("evaluate", ["--policy", "{missing}"], ("--policy", "no-such-file")),
    ("evaluate", ["--policy", "{policy_acts}"], ("--policy", "activations")),
    ("evaluate", ["--policy", "{policy_post}"], ("--policy", "sigmoid")),
    ("evaluate", ["--policy", "{policy_format}"], ("--policy", "something-else")),
    # export
    ("export", ["--out", "{dir}"], ("--out", "a-folder")),
    ("export", ["--out", "x.json", "--format", "nope"], ("--format", "nope")),
    ("export", ["--out", "gains.txt"], ("--out", "gains.txt", ".json")),
    ("export", ["--out", "x.json", "--from", "{bad_json}"], ("--from", "broken.json")),
    ("export", ["--out", "x.json", "--from", "{json_list}"], ("--from", "list.json")),
    ("export", ["--out", "x.json", "--from", "{json_shape}"], ("--from", "shape.json")),
    ("export", ["--out", "x.json", "--from", "{missing}"], ("--from", "no-such-file")),
    ("export", ["--out", "x.json", "-c", "nope"], ("nope",)),
    ("export", ["--out", "x.json", "--sample-time", "inf"], ("--sample-time", "inf")),
    ("export", ["--out", "{under_file}"], ("--out", "plain.txt")),
    # train
    ("train", ["--algo", "nope"], ("--algo", "nope")),
    ("train", ["--steps", "0"], ("--steps", "0")),
    ("train", ["--eval-every", "-1"], ("--eval-every", "-1")),
    ("train", ["--env", "nope", "--steps", "10"], ("--env", "nope")),
    ("train", ["--env-arg", "foo", "--steps", "10"], ("--env-arg", "foo")),
    ("train", ["--config", "{bad_toml}", "--steps", "10"], ("--config", "broken.toml")),
    ("train", ["--out", "{file}", "--steps", "10"], ("--out", "plain.txt")),
    # export-policy
    ("export-policy", ["{missing}"], ("no-such-file",)),
    ("export-policy", ["{zip_broken}"], ("model.zip",)),
    ("export-policy", ["{zip_foreign}"], ("foreign.zip",)),
    ("export-policy", ["{dir}"], ("a-folder",)),
    ("export-policy", ["{zip_sac}"], ("sac_model.zip", "--algo sac")),
    ("export-policy", ["{zip_foreign}", "--algo", "nope"], ("--algo", "nope")),
    ("export-policy", ["{zip_foreign}", "--env", "nope"], ("--env", "nope")),
    # modes
    ("campbell", ["--speeds-kmh", "5-80"], ("--speeds-kmh", "5-80")),
    ("campbell", ["--speeds-kmh", "-5,10"], ("--speeds-kmh", "-5,10")),
    ("campbell", ["--designs", "nope"], ("--designs", "nope")),
    ("campbell", ["--model", "nope"], ("--model", "nope")),
    ("campbell", ["--preset", "nope"], ("--preset", "nope")),
    ("campbell", ["--plot", "{dir}"], ("--plot", "a-folder")),
    ("loop", ["nope"], ("loop kind", "nope")),
    ("loop", ["lqr", "--inputs", "nope"], ("--inputs", "nope")),
    ("loop", ["lqr", "--sample-time", "0"], ("--sample-time", "0")),
    ("loop", ["lqr", "--model", "nope"], ("--model", "nope")),
    ("loop", ["lqr", "--plot", "{dir}"], ("--plot", "a-folder")),
    ("compare", ["{missing}"], ("no-such-file.toml",)),
    ("compare", ["{bad_csv}"], ("profile.csv", "rows")),
    ("compare", ["{csv_nan}"], ("profile_nan.csv",)),
    ("compare", ["{bad_csv}", "--signal", "nope"], ("--signal", "nope")),
    ("compare", ["{bad_csv}", "--window-kmh", "0"], ("--window-kmh", "0")),
    ("compare", ["{bad_csv}", "--decel", "-1"], ("--decel", "-1")),
    ("modes", ["--n-modes", "0"], ("--n-modes", "0")),
    ("modes", ["--kappa", "nan"], ("--kappa", "nan")),
    ("modes", ["--design", "nope"], ("--design", "nope")),
    ("modes", ["--design-file", "{bad_toml}"], ("--design-file", "broken.toml")),
    ("modes", ["--speed-kmh", "-1"], ("--speed-kmh", "-1")),
    ("modes", ["--plot", "{dir}"], ("--plot", "a-folder")),
    # contacts
    ("contacts", ["--kappa", "inf"], ("--kappa", "inf")),
    ("contacts", ["--design", "nope"], ("--design", "nope")),
    ("contacts", ["--design-file", "{missing}"], ("--design-file", "no-such-file")),
    ("contacts", ["--speed-kmh", "nan"], ("--speed-kmh", "nan")),
    ("contacts", ["--plot", "{dir}"], ("--plot", "a-folder")),
    # designs
    ("designs", ["--designs", ""], ("--designs",)),
    ("designs", ["--speeds-kmh", ""], ("--speeds-kmh",)),
    ("designs", ["--speeds-kmh", "a,b"], ("--speeds-kmh", "a,b")),
    ("designs", ["--speeds-kmh", "-5"], ("--speeds-kmh", "-5")),
    ("designs", ["--designs", "nope"], ("--designs", "nope")),
    ("designs", ["--map", "--map-size", "0x0"], ("--map-size", "0x0")),
    ("designs", ["--braking", "--start", "nope"], ("--start", "nope")),
    ("designs", ["--braking", "--t-end", "nan"], ("--t-end", "nan")),
    ("designs", ["--braking", "--integrator", "euler"], ("--integrator", "euler")),
    # study run
    ("study run", ["{missing}"], ("no-such-file",)),
    ("study run", ["{bad_toml}"], ("broken.toml",)),
    ("study run", ["{dir}"], ("a-folder",)),
    ("study run", ["{study_dotdot}", "--workers", "0"], ("name", "escaped")),
    ("study run", ["{study_abs}", "--workers", "0"], ("name", "absolute")),
    ("study run", ["{study_slash}", "--workers", "0"], ("name", "a/b")),
    ("study run", ["{study_nan}", "--workers", "0"], ("t_end", "nan")),
    ("study run", ["{study_ok}", "--workers", "-1"], ("--workers", "-1")),
    ("study run", ["{study_ok}", "--dask-local", "0"], ("--dask-local", "0")),
    ("study run", ["{study_ok}", "--out", "{file}"], ("--out", "plain.txt")),
    # study report
    ("study report", ["{missing}"], ("no-such-file",)),
    ("study report", ["{corrupt_store}"], ("corrupt_study",)),
    ("study report", ["{foreign_store}"], ("foreign_study",)),
    ("study report", ["{file}"], ("plain.txt",)),
    ("study report", ["{empty_dir}"], ("empty_study",)),
    # study status
    ("study status", ["{missing}"], ("no-such-file",)),
    ("study status", ["{corrupt_store}"], ("corrupt_study",)),
    ("study status", ["{foreign_store}"], ("foreign_study",)),
    ("study status", ["{file}"], ("plain.txt",)),
    ("study status", ["{empty_dir}"], ("empty_study",)),
    # optimize (envelope files are validated before anything is computed)
    ("optimize", ["{missing}"], ("no-such-file",)),
    ("optimize", ["{bad_toml}"], ("broken.toml",)),
    ("optimize", ["{dir}"], ("a-folder",)),
    ("optimize", ["{env_neg}"], ("margin", "-1")),
    ("optimize", ["{env_nan}"], ("speed_kmh", "nan")),
    ("optimize", ["{toml_unknown}"], ("no_such_param",)),
    # study check
    ("study check", ["{missing}"], ("no-such-file",)),
    ("study check", ["{bad_toml}"], ("broken.toml",)),
    ("study check", ["{study_nan}"], ("t_end", "nan")),
    ("study check", ["{study_neg}"], ("t_end", "-1")),
    ("study check", ["{study_dotdot}"], ("name", "escaped")),
    ("study check", ["{dir}"], ("a-folder",)),
    # study analyses
    ("study analyses", ["--nope"], ("--nope",)),
    ("study analyses", ["extra"], ("extra",)),
    ("study analyses", ["--json", "--json=1"], ("--json",)),
    ("study analyses", ["--json", "extra"], ("extra",)),
    ("study analyses", ["-x"], ("-x",)),
]
# fmt: on
