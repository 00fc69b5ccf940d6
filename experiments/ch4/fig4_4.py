"""Fig. 4.4: stability maps k_mu vs d_rot, C_rot, l, a, mu_G; fit (2.3), critical speed.

Run: ``python -m experiments.ch4.fig4_4 [--out DIR] [--resolution R]``; writes PNG + CSV
and prints the comparison with the thesis (same code as the ``mtbctl demo`` section).
"""

from __future__ import annotations

import sys

from experiments.ch4._run import run_section

if __name__ == "__main__":
    sys.exit(run_section("fig4_4"))
