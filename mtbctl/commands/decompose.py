"""``mtbctl decompose``: quarter models per sign pattern of a multi-magnet model.

The same analysis as ``mtbctl eig --decompose`` (:mod:`mtbctl.decompose`).
"""

from __future__ import annotations

import typer

from mtbctl.common import (
    ConfigOpt,
    DesignOpt,
    JsonOpt,
    ModelOpt,
    MuLevelOpt,
    PlotOpt,
    PresetOpt,
    SetOpt,
    SpeedOpt,
    console,
    emit,
    resolve_plant,
)
from mtbctl.decompose import decomposition_payload, plot_decomposition, show_decomposition
from mtbctl.validate import ForceOpt


def register(app: typer.Typer) -> None:
    """Add the ``decompose`` command to ``app``."""

    @app.command("decompose")
    def decompose_cmd(
        model: ModelOpt = "four-magnet-lever",
        preset: PresetOpt = "thesis-ch5-lever4",
        set_: SetOpt = None,
        config: ConfigOpt = None,
        design: DesignOpt = None,
        speed_kmh: SpeedOpt = None,
        mu_level: MuLevelOpt = None,
        json_: JsonOpt = False,
        plot: PlotOpt = None,
        force: ForceOpt = False,
    ) -> None:
        """Split the linearisation into one quarter model per sign pattern (asym1, sym1,
        asym2, ... for four magnets; symmetric/asymmetric for two) and check it against the full
        eigenvalues."""
        m, params = resolve_plant(model, preset, set_, config, design, speed_kmh, mu_level)
        data = decomposition_payload(m, params)
        emit(data, json_, show_decomposition)
        if plot is not None:
            out = plot_decomposition(data, plot)
            if not json_:
                console.print(f"plot written to {out}")
