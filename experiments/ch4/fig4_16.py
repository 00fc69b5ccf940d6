"""Fig. 4.16: double-magnet real parts and criteria (4.40)/(4.42) against C_rot.

Run: ``python -m experiments.ch4.fig4_16 [--out DIR] [--resolution R]``; writes PNG + CSV
and prints the comparison with the thesis (same code as the ``mtbctl demo`` section).
"""

from __future__ import annotations

import sys

from experiments.ch4._run import run_section

if __name__ == "__main__":
    sys.exit(run_section("fig4_16"))
