"""Report section ``rl`` (mtbctl/report/rl.py): shipped policies, discovery and skipping.

Reference numbers: controllers/rl/policies/results.md (harness, scenario nominal): LQR voltage
reduces the F_B vibration RMS by ~100 %, ppo-single-voltage-stack4 by 92 % at
F_B,eq 5684 N (LQR 2897 N), i.e. by raising the mean voltage; the project's RL target is
>= 90 % of the LQR's reduction at an equal F_B,eq (within 2 %, docs/model_notes.md).
"""

from __future__ import annotations

import shutil

import pytest

from mtbctl.report import rl as rl_section
from mtbctl.report.registry import ReportContext, load_sections
from mtbctl.report.rl import find_policies, policy_roots, rl_policy


def test_registered():
    assert "rl" in {s.key for s in load_sections()}


def test_shipped_policies_found():
    roots = policy_roots()
    assert roots, "the shipped policies (controllers/rl/policies) are missing"
    names = [n for n, _ in find_policies(roots)]
    assert "ppo-single-voltage-stack4" in names
    # only single-magnet voltage policies: no pressure or double-magnet ones
    assert not any("pressure" in n or "double" in n for n in names)


def test_find_policies_needs_json_and_npz(tmp_path):
    src = next(f for n, f in find_policies(policy_roots()) if n == "ppo-single-voltage")
    d = tmp_path / "mine"
    d.mkdir()
    shutil.copy(src, d / "policy.json")
    assert find_policies([tmp_path]) == []  # no npz: not loadable, not listed
    shutil.copy(src.with_suffix(".npz"), d / "policy.npz")
    assert [n for n, _ in find_policies([tmp_path])] == ["mine"]
    assert find_policies([tmp_path], actuator="pressure") == []


@pytest.mark.slow
def test_section_with_shipped_policies(tmp_path):
    res = rl_policy(ReportContext(out=tmp_path, resolution=0.3))
    assert (tmp_path / "rl_bars.png").stat().st_size > 10_000
    assert "lqr-voltage" in (tmp_path / "rl_table.csv").read_text()
    c, contract = res.comparisons
    assert c.kind == "control" and contract.kind == "control"
    # no shipped policy brakes like the LQR (within 2 %): the target is not met, and the
    # stack4 policy's 92 % come with a raised mean force, reported as such
    assert c.verdict.startswith("target not met")
    row = next(line for line in res.markdown.splitlines()
               if line.startswith("| rl-ppo-single-voltage-stack4 |") and "mean force" in line)
    assert "raises the mean force" in row
    share = float(row.split("|")[2].strip().rstrip(" %"))
    assert 85.0 <= share <= 100.0
    # the policies trained under the braking-force contract (thesis-ch5), on a braking
    # run: docs/envs.md gives 60.8 N for sac-bc-single-v against the washout LQR's
    # 54.4 N and the open loop's 11 501 N, at F_B,eq / demand 0.995
    assert contract.verdict == "target met"
    pct, ratio = contract.model.split(" % (F_B,eq/demand ")
    assert 99.0 <= float(pct) <= 100.0
    assert abs(float(ratio.rstrip(")")) - 1.0) <= 0.02
    rows = {line.split("|")[3].strip(): line for line in res.markdown.splitlines()
            if line.startswith("| single | brake-mean |")}
    assert {"none", "lqr-voltage-hp", "rl-bc-single-v", "rl-sac-bc-single-v"} <= set(rows)
    assert float(rows["rl-sac-bc-single-v"].split("|")[4]) == pytest.approx(60.8, abs=1.0)


def test_section_skipped_without_policy(tmp_path, monkeypatch):
    monkeypatch.setattr(rl_section, "policy_roots", lambda out=None: [])
    res = rl_policy(ReportContext(out=tmp_path, resolution=0.3))
    assert res.comparisons == [] and res.markdown.startswith("Skipped")
    assert "--with-rl" in res.markdown
    assert not (tmp_path / "rl_bars.png").exists()


@pytest.mark.slow
def test_with_rl_trains_when_nothing_found(tmp_path, monkeypatch):
    """--with-rl trains into <out>/rl-policy (training replaced by a copy: 100k steps are
    minutes) and the section then evaluates that policy."""
    shipped = dict(find_policies(policy_roots()))["ppo-single-voltage-stack4"]
    calls = []

    def fake_train(out, steps=rl_section.TRAIN_STEPS, seed=0):
        calls.append(out)
        out.mkdir(parents=True)
        for ext in (".json", ".npz"):
            shutil.copy(shipped.with_suffix(ext), (out / "best_policy").with_suffix(ext))
        return out / "best_policy.json"

    monkeypatch.setattr(rl_section, "policy_roots",
                        lambda out=None: [out] if out is not None else [])
    monkeypatch.setattr(rl_section, "train_small_policy", fake_train)
    res = rl_policy(ReportContext(out=tmp_path, resolution=0.3, options={"with_rl": True}))
    assert calls == [tmp_path / "rl-policy"]
    assert "rl-rl-policy" in res.markdown
    # the stack4 policy wins by raising the mean force: reported, not counted as met
    assert res.comparisons[0].verdict.startswith("target not met: the policy raises F_B,eq")


def test_policies_ship_as_package_data_of_controllers_rl():
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    cfg = tomllib.loads((root / "pyproject.toml").read_text(encoding="utf-8"))["tool"]
    assert "experiments*" not in cfg["setuptools"]["packages"]["find"]["include"]
    patterns = cfg["setuptools"]["package-data"]["controllers.rl"]
    assert rl_section.SHIPPED_DIR == root / "controllers" / "rl" / "policies"
    shipped = {p.relative_to(rl_section.SHIPPED_DIR.parent).as_posix()
               for p in rl_section.SHIPPED_DIR.rglob("*policy.*")}
    assert shipped, "no shipped policy"
    covered = {s for s in shipped
               if any(Path(s).match(pat) for pat in patterns)}
    assert covered == {s for s in shipped if s.endswith((".json", ".npz"))}
