"""Mutation check: a deliberate physics error in the model code must fail the tests.

Each mutant edits one line of the model code in a temporary copy of the repository,
runs the physics tests that guard it there and reports whether they failed (they must).
The working tree is never touched.

    python -m experiments.checks.mutation            # all mutants
    python -m experiments.checks.mutation --json     # machine-readable

Mutants (both physics errors that earlier versions of the suite let through):

- ``d_rot x 1.2``: the rotational damping of (3.2)/(4.19) 20 % too large;
- ``k_mu x 1.5``: the friction slope of the linearised law (Section 3.1.1) 50 % too steep.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

TESTS = ["tests/test_energy.py", "tests/test_lever4.py", "tests/test_stability.py",
         "tests/test_limit_cycle.py"]


@dataclass(frozen=True)
class Mutant:
    """One deliberate error: ``old`` replaced by ``new`` in ``path`` (exactly once)."""

    name: str
    path: str
    old: str
    new: str


MUTANTS = (
    Mutant("d_rot x 1.2", "plant/mechanics.py", "    return c_rot, d_rot\n",
           "    return c_rot, 1.2 * d_rot\n"),
    Mutant("k_mu x 1.5", "plant/friction.py", "    return mu_G + k_mu * (v_slide - v_ref)\n",
           "    return mu_G + 1.5 * k_mu * (v_slide - v_ref)\n"),
)


def run_mutant(m: Mutant, tests: list[str]) -> dict:
    """Apply ``m`` in a temporary copy of the repository and run ``tests`` there."""
    with tempfile.TemporaryDirectory() as tmp:
        dst = Path(tmp) / "repo"
        shutil.copytree(ROOT, dst, ignore=shutil.ignore_patterns(
            ".git", "__pycache__", "*.egg-info", "mtbctl-out", ".pytest_cache"))
        f = dst / m.path
        src = f.read_text()
        if src.count(m.old) != 1:
            raise SystemExit(f"mutant {m.name!r}: the line to mutate is not unique in {m.path}")
        f.write_text(src.replace(m.old, m.new))
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p",
                               "no:cacheprovider", *tests], cwd=dst, capture_output=True,
                              text=True)
        last = (proc.stdout.strip().splitlines() or [""])[-1]
    return {"mutant": m.name, "file": m.path, "killed": proc.returncode == 1,
            "pytest_exit": proc.returncode, "summary": last}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the results as JSON")
    args = ap.parse_args(argv)
    results = [run_mutant(m, TESTS) for m in MUTANTS]
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        for r in results:
            verdict = "killed (tests fail, as they must)" if r["killed"] else "SURVIVED"
            print(f"{r['mutant']:<12} {r['file']:<20} {verdict}: {r['summary']}")
    return 0 if all(r["killed"] for r in results) else 1


if __name__ == "__main__":
    raise SystemExit(main())
