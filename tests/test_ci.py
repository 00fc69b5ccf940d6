"""CI runs what the README tells a developer to run, and lints and type-checks the code."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _readme_test_command() -> str:
    text = (ROOT / "README.md").read_text("utf-8")
    cmds = [ln for ln in re.findall(r"```bash\n(.*?)\n```", text, re.S) if "pytest" in ln]
    assert len(cmds) == 1, cmds
    return cmds[0]


def _ci_lines() -> list[str]:
    text = (ROOT / ".ci" / "run").read_text("utf-8")
    lines = (ln.strip() for ln in text.splitlines())
    return [ln for ln in lines if ln and not ln.startswith("#")]


def test_ci_installs_and_runs_the_readme_test_command():
    readme = _readme_test_command()
    extra = re.search(r'pip install -e "\.\[(\w+)\]"', readme).group(1)
    pytest_cmd = re.search(r"python -m pytest[^&]*$", readme).group(0).strip()
    ci = _ci_lines()
    assert any(re.fullmatch(rf'python -m pip install --quiet -e "\.\[{extra}\]"', ln)
               for ln in ci), ci
    assert pytest_cmd in ci  # the same default run, nothing weaker


def test_ci_lints_and_type_checks_before_the_tests():
    ci = _ci_lines()
    first_test = next(i for i, ln in enumerate(ci) if ln.startswith("python -m pytest"))
    assert ci.index("ruff check .") < ci.index("mypy") < first_test


def test_the_installed_extra_holds_the_tools_ci_runs():
    extra = re.search(r'pip install -e "\.\[(\w+)\]"', _readme_test_command()).group(1)
    project = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["project"]
    extras = project["optional-dependencies"]
    reqs = " ".join(extras[extra])
    for tool in ("ruff", "mypy"):
        assert tool in reqs, (tool, extras[extra])
    if "mtbctl[test]" in reqs:
        reqs += " " + " ".join(extras["test"])
    for tool in ("pytest", "pytest-xdist"):
        assert tool in reqs


def test_mypy_checks_the_four_packages_without_blanket_ignores():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text("utf-8"))["tool"]["mypy"]
    assert set(cfg["packages"]) == {"plant", "envs", "controllers", "mtbctl"}
    assert not cfg.get("ignore_errors") and not cfg.get("ignore_missing_imports")
    ours = ("plant", "envs", "controllers", "mtbctl")
    for ov in cfg.get("overrides", []):
        mods = ov["module"] if isinstance(ov["module"], list) else [ov["module"]]
        assert not any(m.split(".")[0] in ours for m in mods), mods
        assert not ov.get("ignore_errors"), ov
