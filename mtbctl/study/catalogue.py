"""The complete registry of study analyses, controllers and scenarios.

Importing this module imports every analysis module, which registers its analyses
(``steady_state``, ``eig``: :mod:`mtbctl.study.analyses`; ``closed_loop``:
:mod:`mtbctl.study.closed_loop`; ``braking``, ``limit_cycle`` and their scenarios and
controllers: :mod:`mtbctl.study.timedomain`) into :mod:`mtbctl.study.registry`. Code that
looks analyses up by name (study files, workers, the CLI) imports them from here.
"""

from __future__ import annotations

from mtbctl.study import analyses as _analyses
from mtbctl.study import closed_loop as _closed_loop
from mtbctl.study import timedomain as _timedomain
from mtbctl.study.registry import (
    ANALYSES,
    CONTROLLERS,
    PLANT_ERRORS,
    SCENARIOS,
    PointContext,
    analysis_by_name,
)

__all__ = ["ANALYSES", "CONTROLLERS", "PLANT_ERRORS", "SCENARIOS", "PointContext",
           "analysis_by_name"]

_REGISTERING_MODULES = (_analyses, _closed_loop, _timedomain)
"""The modules whose import registered the shipped analyses."""
