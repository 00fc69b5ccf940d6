"""Symmetry-adapted decomposition of a linearisation, for ``eig --decompose``.

:func:`decomposition_payload` finds the steady state, linearises, splits the state
matrix into one quarter model per sign pattern (:mod:`plant.symmetry`) and returns a
JSON-ready dict; :func:`show_decomposition` prints it as a rich table and
:func:`plot_decomposition` draws the eigenvalues per pattern. The ``eig`` command adds
``--decompose`` by calling these three; ``mtbctl decompose`` is the standalone command.

JSON schema (stable keys)::

    {
      "model": str, "design": str, "speed_kmh": float, "kappa": float,
      "coupling": float,          # max off-block entry / max |A| (0 = exact split)
      "reproduces_full": bool,    # pattern eigenvalues == full eigenvalues (1e-9 rel.)
      "patterns": {
        NAME: {"signs": [int, ...],            # over the magnets A, B, ...
               "eigenvalues": [{"re": 1/s, "im": 1/s, "f_hz": Hz}, ...],
               "max_re": 1/s, "stable": bool}
      },
      "full_eigenvalues": [{"re", "im", "f_hz"}, ...]
    }
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from rich.table import Table

from mtbctl.common import console
from plant.linearize import linear_matrices
from plant.operating_point import find_steady_state
from plant.params import BrakeParams
from plant.symbolic import SymbolicModel
from plant.symmetry import decompose, default_patterns
from plant.units import ms_to_kmh

__all__ = ["decomposition_payload", "plot_decomposition", "show_decomposition"]


def _eig_list(ev: np.ndarray) -> list[dict[str, float]]:
    return [{"re": float(z.real), "im": float(z.imag), "f_hz": float(abs(z.imag) / (2 * np.pi))}
            for z in ev]


def decomposition_payload(model: SymbolicModel, params: BrakeParams) -> dict[str, Any]:
    """Steady state, linearisation and per-pattern decomposition as a JSON-ready dict."""
    op = find_steady_state(model, params)
    A = linear_matrices(model, op).A
    pats = default_patterns(model)
    dec = decompose(A, model.magnet_states, pats)
    full = np.linalg.eigvals(A)
    full = full[np.argsort(-full.real, kind="stable")]
    joined = np.sort_complex(np.concatenate(list(dec.eigenvalues.values())))
    scale = max(np.abs(full).max(), 1e-300)
    ok = bool(np.abs(joined - np.sort_complex(full)).max() <= 1e-9 * scale)
    return {
        "model": model.name,
        "design": model.info.design,
        "speed_kmh": float(ms_to_kmh(params.v)),
        "kappa": float(params.kappa),
        "coupling": dec.coupling,
        "reproduces_full": ok,
        "patterns": {
            name: {
                "signs": [int(s) for s in pats[name]],
                "eigenvalues": _eig_list(ev),
                "max_re": float(ev.real.max()),
                "stable": bool(ev.real.max() < 0),
            }
            for name, ev in dec.eigenvalues.items()
        },
        "full_eigenvalues": _eig_list(full),
    }


def show_decomposition(data: dict[str, Any]) -> None:
    """Print a decomposition payload as a rich table."""
    table = Table(
        title=(f"{data['model']} ({data['design']}) at {data['speed_kmh']:.1f} km/h, "
               f"kappa = {data['kappa']:g}: quarter models per sign pattern"),
        caption=(f"off-block coupling {data['coupling']:.1e}; pattern eigenvalues "
                 f"{'reproduce' if data['reproduces_full'] else 'DO NOT reproduce'} "
                 "the full model's"),
    )
    for col in ("pattern", "signs", "eigenvalues (1/s)", "f (Hz)", "max Re", "stable"):
        table.add_column(col)
    for name, d in data["patterns"].items():
        ev = ", ".join(f"{e['re']:.3f}{e['im']:+.2f}j" for e in d["eigenvalues"])
        f = ", ".join(f"{e['f_hz']:.1f}" for e in d["eigenvalues"] if e["im"] > 0) or "-"
        signs = "(" + ",".join("+" if s > 0 else "-" for s in d["signs"]) + ")"
        table.add_row(name, signs, ev, f, f"{d['max_re']:.3f}",
                      "[green]yes[/]" if d["stable"] else "[red]no[/]")
    console.print(table)


def plot_decomposition(data: dict[str, Any], path: Path) -> Path:
    """Eigenvalues in the complex plane, coloured by pattern, written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from plant.atomic_io import atomic_savefig

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for name, d in data["patterns"].items():
        ev = [(e["re"], e["im"] / (2 * np.pi)) for e in d["eigenvalues"]]
        re_ev, f_ev = zip(*ev)
        ax.scatter(re_ev, f_ev, label=name, s=30)
    ax.axvline(0.0, color="k", lw=0.6)
    ax.set_xlabel("Re(lambda) (1/s)")
    ax.set_ylabel("Im(lambda) / 2 pi (Hz)")
    ax.set_title(f"{data['model']} ({data['design']}), {data['speed_kmh']:.1f} km/h")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    out = atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return out
