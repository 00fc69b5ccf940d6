"""Compile a generated controller header into a small C program and run it on a
recorded measurement sequence (the C-versus-Python checks of the export tests)."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np

CC = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
"""The system C compiler (None: the C tests skip)."""


def c_outputs(header: Path, prefix: str, ny: int, nu: int, ys) -> np.ndarray:
    """Inputs (len(ys), nu) the header's ``<prefix>_update`` computes for ``ys``.

    The program is built next to ``header`` with ``-std=c99 -Wall -Wextra -Werror``
    (any warning fails the test), reads the measurements from stdin and prints every
    input with 17 digits.
    """
    d = Path(header).parent
    (d / "main.c").write_text(f"""#include <stdio.h>
#include "{Path(header).name}"
int main(void) {{
    {prefix}_state s; double y[{ny}], u[{nu}]; int k, i;
    {prefix}_reset(&s);
    for (k = 0; k < {len(ys)}; ++k) {{
        for (i = 0; i < {ny}; ++i) if (scanf("%lf", &y[i]) != 1) return 1;
        {prefix}_update(&s, y, u);
        for (i = 0; i < {nu}; ++i) printf("%.17g ", u[i]);
        printf("\\n");
    }}
    return 0;
}}
""")
    exe = d / "main"
    r = subprocess.run([CC or "cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-o",
                        str(exe), str(d / "main.c"), "-lm"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = subprocess.run([str(exe)], input=" ".join(f"{v:.17g}" for y in ys for v in y),
                         capture_output=True, text=True, check=True).stdout
    return np.array([[float(v) for v in line.split()] for line in out.strip().splitlines()])
