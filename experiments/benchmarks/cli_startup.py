"""Start-up time of the command line: ``mtbctl --help`` against a bare interpreter.

Each round runs, as fresh processes from the repository root (so this checkout's
package is imported), ``python -c pass`` (the interpreter's own start-up, including
the site packages' ``.pth`` hooks), ``python -m mtbctl --help`` (the root help: lists
the commands without importing any command module) and ``python -m mtbctl params
--help`` (one command module imported); the rounds are interleaved, so a change of
machine load hits all three alike. Reported: the median wall time and the median CPU
time (user + system of the child, ``resource.getrusage(RUSAGE_CHILDREN)``) over
``--rounds`` (default 7), the load average, and the slowest imports of the root help
(``python -X importtime``, cumulative µs). Target: root help <= 0.5 s wall.

Run: ``python experiments/benchmarks/cli_startup.py [--rounds 7] [--json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["main"]

ROOT = Path(__file__).resolve().parents[2]

COMMANDS = {
    "python -c pass": ["-c", "pass"],
    "mtbctl --help": ["-m", "mtbctl", "--help"],
    "mtbctl params --help": ["-m", "mtbctl", "params", "--help"],
}


def _run(args: list[str]) -> tuple[float, float]:
    """Wall and CPU seconds of one fresh ``python args`` process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def slowest_imports(n: int = 12) -> list[tuple[str, int]]:
    """The ``n`` top-level imports of ``mtbctl --help`` with the largest cumulative
    import time (µs), from ``python -X importtime``."""
    out = subprocess.run([sys.executable, "-X", "importtime", "-m", "mtbctl", "--help"],
                         cwd=ROOT, capture_output=True, text=True, check=True).stderr
    rows = []
    for line in out.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, cum, name = line[len("import time:"):].split("|")
        if name.startswith(" ") and not name.startswith("  "):  # top level only
            rows.append((name.strip(), int(cum)))
    return sorted(rows, key=lambda r: -r[1])[:n]


def main(argv: list[str] | None = None) -> dict:
    """Run the benchmark and print the medians; returns them."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--json", action="store_true", help="print JSON only")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    for cmd in COMMANDS.values():  # warm the file cache and the compiled bytecode
        _run(cmd)
    walls: dict[str, list[float]] = {k: [] for k in COMMANDS}
    cpus: dict[str, list[float]] = {k: [] for k in COMMANDS}
    for _ in range(args.rounds):
        for key, cmd in COMMANDS.items():
            w, c = _run(cmd)
            walls[key].append(w)
            cpus[key].append(c)
    out = {
        "rounds": args.rounds, "load_average_1min": load0,
        "wall_s": {k: statistics.median(v) for k, v in walls.items()},
        "cpu_s": {k: statistics.median(v) for k, v in cpus.items()},
        "slowest_imports_us": slowest_imports(),
        "load_average_1min_end": os.getloadavg()[0],
    }
    if not args.json:
        print(f"{'command':24s} {'wall (s)':>9s} {'CPU (s)':>9s}")
        for k in COMMANDS:
            print(f"{k:24s} {out['wall_s'][k]:9.3f} {out['cpu_s'][k]:9.3f}")
        print("slowest imports of mtbctl --help (cumulative µs):")
        for name, us in out["slowest_imports_us"]:
            print(f"  {name:40s} {us:8d}")
        print(f"load average {load0:.2f} -> {out['load_average_1min_end']:.2f}")
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
