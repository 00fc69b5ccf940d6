"""Fig. 4.14: root loci and real parts of the double-magnet models over 2 c_x b^2/c_rot.

Run: ``python -m experiments.ch4.fig4_14 [--out DIR] [--resolution R]``; writes PNG + CSV
and prints the comparison with the thesis (same code as the ``mtbctl demo`` section).
"""

from __future__ import annotations

import sys

from experiments.ch4._run import run_section

if __name__ == "__main__":
    sys.exit(run_section("fig4_14"))
