"""Fig. 4.1: roots of the single-magnet model at C_rot = 1.

Run: ``python -m experiments.ch4.fig4_1 [--out DIR] [--resolution R]``; writes PNG + CSV
and prints the comparison with the thesis (same code as the ``mtbctl demo`` section).
"""

from __future__ import annotations

import sys

from experiments.ch4._run import run_section

if __name__ == "__main__":
    sys.exit(run_section("fig4_1"))
