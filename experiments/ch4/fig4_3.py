"""Fig. 4.3: coefficients a_ij and the addends of the criteria against C_rot; the a22 border.

Run: ``python -m experiments.ch4.fig4_3 [--out DIR] [--resolution R]``; writes PNG + CSV
and prints the comparison with the thesis (same code as the ``mtbctl demo`` section).
"""

from __future__ import annotations

import sys

from experiments.ch4._run import run_section

if __name__ == "__main__":
    sys.exit(run_section("fig4_3"))
