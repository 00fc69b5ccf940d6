"""Fig. 4.2: steady state and criteria (4.16)/(4.17) against C_rot; the (4.17) border.

Run: ``python -m experiments.ch4.fig4_2 [--out DIR] [--resolution R]``; writes PNG + CSV
and prints the comparison with the thesis (same code as the ``mtbctl demo`` section).
"""

from __future__ import annotations

import sys

from experiments.ch4._run import run_section

if __name__ == "__main__":
    sys.exit(run_section("fig4_2"))
