"""Report section ``rl`` (mtbctl/report/rl.py): shipped policies, discovery and skipping.

Reference numbers: experiments/rl/out/results.md (harness, scenario nominal): LQR voltage
reduces the F_B vibration RMS by ~100 %, ppo-single-voltage-stack4 by 92 % at
F_B,eq 5684 N (LQR 2897 N); the issue-6 target is >= 90 % of the LQR's reduction at an
equal or better F_B,eq.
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
    assert roots, "experiments/rl/out not found through the experiments package"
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
    (c,) = res.comparisons
    # stack4 policy: 92 % of LQR's reduction at F_B,eq 5684 N >= 2897 N (results.md)
    assert c.verdict == "reproduced (target met)"
    share = float(c.model.split("%")[0])
    assert 90.0 <= share <= 100.0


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
    assert res.comparisons[0].verdict == "reproduced (target met)"
