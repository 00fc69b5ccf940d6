"""``mtbctl evaluate --policy`` (mtbctl/commands/control.py): an exported RL policy runs
in the evaluation harness beside the designed controllers."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from controllers import catalogue
from tests.cli_run import run_cli

ROOT = Path(__file__).resolve().parents[1]
POLICY = ROOT / "controllers" / "rl" / "policies" / "ppo-single-voltage-stack4" / "policy.npz"


@pytest.fixture
def clean_controllers():
    """register_policy adds to the module-level registry: restore it afterwards."""
    before = dict(catalogue.CONTROLLERS)
    yield
    catalogue.CONTROLLERS.clear()
    catalogue.CONTROLLERS.update(before)


def test_evaluate_policy_beside_lqr(capsys, clean_controllers):
    """The shipped PPO export (controllers/rl/policies/results.md: it damps the nominal limit
    cycle) and LQR on the same scenario, seed and baseline."""
    argv = ["evaluate", "-c", "lqr-voltage", "--policy", str(POLICY), "--scenario",
            "nominal", "--json"]
    assert run_cli(argv) == 0
    runs = {r["controller"]: r for r in json.loads(capsys.readouterr().out)["runs"]}
    assert set(runs) == {"lqr-voltage", "rl-ppo-single-voltage-stack4"}
    rl, lqr = runs["rl-ppo-single-voltage-stack4"], runs["lqr-voltage"]
    assert rl["baseline"] == lqr["baseline"]  # same scenario, same reference
    assert rl["info"]["seed"] == lqr["info"]["seed"] == 0
    base = rl["baseline"]["F_B_vib_rms"]
    # the open-loop limit cycle has an F_B vibration of kN (Fig. 4.4); the policy damps it
    # by more than a factor 5, its voltage commands stay within the 0-200 V supply
    assert base > 1e3
    assert rl["metrics"]["F_B_vib_rms"] < 0.2 * base
    assert rl["metrics"]["u_max"] > rl["metrics"]["u_min"]  # it acts
    assert 0.0 <= rl["metrics"]["u_min"] and rl["metrics"]["u_max"] <= 200.0 + 1e-9
    assert rl["metrics"]["closed_loop_max_re"] < 0  # linearised policy stabilises


def test_evaluate_policy_named_and_errors(tmp_path, capsys, clean_controllers):
    assert run_cli(["evaluate", "--policy", f"mine={POLICY.with_suffix('.json')}",
                 "--scenario", "moon"]) == 2
    assert "scenario 'moon' is unknown" in " ".join(capsys.readouterr().err.split())
    assert "rl-mine" in catalogue.CONTROLLERS
    assert run_cli(["evaluate", "--policy", str(tmp_path / "policy.npz")]) == 2
    assert "no policy export" in " ".join(capsys.readouterr().err.split())
    assert run_cli(["evaluate"]) == 2
    assert "--controller or --policy" in " ".join(capsys.readouterr().err.split())
