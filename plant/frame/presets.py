"""Frame presets and the section-property tuning against the braking-state modes.

Preset ``thesis-ch5``: geometry of :class:`~plant.frame.geometry.FrameGeometry` (sources
in its docstring), braking-state supports of
:class:`~plant.frame.supports.BrakingSupports` (magnetic centring from Table 5.1), modal
damping D = 0.01 (Table 5.3) and section properties tuned by :func:`tune_sections`
towards the measured / FE modes of thesis 2.3 and 5.2: 1st asymmetric ≈ 8 Hz, 1st
symmetric ≈ 18 Hz, 2nd asymmetric ≈ 28 Hz, besides the lateral rigid-body mode.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import least_squares

from plant.frame.assembly import assemble_frame
from plant.frame.geometry import FrameGeometry, FrameSections, Section, rectangular_section
from plant.frame.reduction import full_modes
from plant.frame.supports import BrakingSupports

if TYPE_CHECKING:
    from plant.params import BrakeParams

__all__ = [
    "PRESETS",
    "SECTION_SETS",
    "TARGETS_HZ",
    "FramePreset",
    "braking_state_modes",
    "segmented_magnets",
    "tune_sections",
]

#: Braking-state target frequencies (Hz), thesis 2.3 (8 and 28 Hz measured on the shaker,
#: 28 Hz in service), 5.2 / Fig. 5.2 (mode order), 18 Hz from docs/model_notes.md.
TARGETS_HZ: dict[str, float] = {"asym1": 8.0, "sym1": 18.0, "asym2": 28.0}

#: Tunable section fields, "member.field".
TUNABLE: tuple[str, ...] = ("rod.Iz", "beam.Iz", "rod.J", "beam.J", "rod.Iy", "beam.Iy")


#: Starting sections of the tuning (steel; beam ≈ 18.8 kg/m, rod ≈ 9.4 kg/m; assumed).
START_SECTIONS = FrameSections(
    beam=Section(A=2.4e-3, Iy=1.28e-6, Iz=1.8e-7, J=5.0e-7),
    rod=Section(A=1.2e-3, Iy=3.6e-7, Iz=4.0e-8, J=1.4e-7),
)

#: Tuned sections of preset ``thesis-ch5``, obtained with
#: ``tune_sections(FramePreset("start", sections=START_SECTIONS),
#: params=("rod.Iz", "beam.Iz", "rod.J", "beam.Iy"), weights={"asym1": 0.3})``
#: (bounds factor 4, braking-state supports of :class:`BrakingSupports`), rounded to three
#: digits; reached (unreduced model): lateral 9.89 Hz, asym1 11.3 Hz (target 8, missed:
#: magnetic centring floor, plant/frame/NOTES.md), sym1 18.2 Hz, asym2 27.5 Hz.
#: ``experiments/frame/tune_frame.py`` re-runs the tuning and prints the table.
THESIS_CH5_SECTIONS = FrameSections(
    beam=Section(A=2.4e-3, Iy=3.02e-6, Iz=3.42e-7, J=5.0e-7),
    rod=Section(A=1.2e-3, Iy=3.6e-7, Iz=4.03e-8, J=8.44e-8),
)


#: Named section sets. ``"ch5-2026"`` holds the sections of preset ``thesis-ch5`` that an
#: independent space-frame FE (another code, magnets as exact rigid bodies) checked:
#: tests/frame/test_fe_regression.py pins the beam model on it, so re-tuning a preset
#: (which should get a new set) cannot silently change the structural model.
SECTION_SETS: dict[str, FrameSections] = {"ch5-2026": THESIS_CH5_SECTIONS}


@dataclass(frozen=True)
class FramePreset:
    """Complete structural description of one frame variant.

    Attributes
    ----------
    name : str
        Preset name.
    geometry : FrameGeometry
        Geometry.
    sections : FrameSections
        Member sections.
    supports : BrakingSupports
        Linear braking-state supports used for tuning and mode tables.

    Notes
    -----
    The modal damping ratio of the frame is the parameter set's ``D`` (Table 5.3: 0.01),
    not a preset field, so ``--set D=...`` reaches the frame model.
    """

    name: str
    geometry: FrameGeometry = field(default_factory=FrameGeometry)
    sections: FrameSections = field(default_factory=lambda: THESIS_CH5_SECTIONS)
    supports: BrakingSupports = field(default_factory=BrakingSupports)


def _with_values(sections: FrameSections, values: Mapping[str, float]) -> FrameSections:
    new = {"beam": sections.beam, "rod": sections.rod}
    for key, v in values.items():
        member, fld = key.split(".")
        if member not in new or fld not in ("A", "Iy", "Iz", "J"):
            raise ValueError(f"tunable parameter {key!r} must be one of {TUNABLE}")
        new[member] = replace(new[member], **{fld: float(v)})
    return replace(sections, beam=new["beam"], rod=new["rod"])


def braking_state_modes(
    preset: FramePreset, n: int = 12, brake_params: BrakeParams | None = None
) -> list:
    """Labelled braking-state modes (unreduced model) of a preset.

    Parameters
    ----------
    preset : FramePreset
        Frame preset.
    n : int
        Number of lowest modes.
    brake_params : BrakeParams, optional
        Parameters of the magnetic centring (default preset ``thesis-ch5``); any override
        of the magnetic or electric fields changes the centring and hence the modes.
    """
    model = assemble_frame(preset.geometry, preset.sections)
    return full_modes(model, preset.supports.springs(brake_params), n)


def tune_sections(
    preset: FramePreset,
    params: Sequence[str] = ("rod.Iz", "beam.Iz", "rod.J", "beam.Iy"),
    targets: Mapping[str, float] = TARGETS_HZ,
    bounds_factor: float = 4.0,
    weights: Mapping[str, float] | None = None,
    brake_params: BrakeParams | None = None,
) -> tuple[FramePreset, dict[str, float], dict[str, float]]:
    """Tune section parameters so the braking-state modes approach the targets.

    Least squares (``scipy.optimize.least_squares``, trust-region reflective) on
    ``log(f_label / f_target)`` over ``log`` of the chosen section values, each bounded to
    ``[x0/bounds_factor, x0·bounds_factor]`` around the preset's values (keeps them
    physical: areas, hence masses, are not tuned).

    Parameters
    ----------
    preset : FramePreset
        Starting preset.
    params : sequence of str
        Section fields to tune, from :data:`TUNABLE`.
    targets : mapping of str to float
        Mode label → target frequency (Hz).
    bounds_factor : float
        Allowed change factor of each parameter, > 1. The default 4 keeps the track-rod
        in-plane ``Iz`` ≥ 1e-8 m⁴ (a 120 mm × 10 mm flat bar of the rod's area), i.e.
        excludes mechanism-like rods.
    weights : mapping of str to float, optional
        Residual weights per label (default 1; ``asym1`` cannot reach 8 Hz,
        plant/frame/NOTES.md, so the preset was tuned with weight 0.3 on it).
    brake_params : BrakeParams, optional
        Parameters of the magnetic centring, see :func:`braking_state_modes`.

    Returns
    -------
    (FramePreset, dict, dict)
        Tuned preset, tuned parameter values, reached frequencies per label (Hz).
    """
    if not bounds_factor > 1.0:
        raise ValueError(f"bounds_factor = {bounds_factor!r} must be > 1")
    x0 = np.log([getattr(getattr(preset.sections, p.split(".")[0]), p.split(".")[1])
                 for p in params])
    labels = list(targets)

    def freqs(x: np.ndarray) -> dict[str, float]:
        secs = _with_values(preset.sections, dict(zip(params, np.exp(x))))
        modes = braking_state_modes(replace(preset, sections=secs), 16, brake_params)
        return {m.label: m.freq_hz for m in modes}

    def resid(x: np.ndarray) -> np.ndarray:
        got = freqs(x)
        w = weights or {}
        return np.array([w.get(lab, 1.0) * np.log(got.get(lab, 10 * targets[lab]) / targets[lab])
                         for lab in labels])

    lb = x0 - np.log(bounds_factor)
    ub = x0 + np.log(bounds_factor)
    sol = least_squares(resid, x0, bounds=(lb, ub), diff_step=1e-3, xtol=1e-6, max_nfev=200)
    values = dict(zip(params, np.exp(sol.x).tolist()))
    tuned = replace(preset, sections=_with_values(preset.sections, values))
    return tuned, values, freqs(sol.x)


def segmented_magnets(factor: float) -> FramePreset:
    """Preset ``thesis-ch5`` with elastic (segmented) magnets.

    Each magnet becomes a chain of massless segments with the section of a solid steel
    core 0.12 m × 0.12 m whose stiffness is multiplied by ``factor`` (a physical candidate:
    a real magnet is endpieces and intermediate elements held in a coil body, thesis
    3.1.2 and Fig. 3.3, far softer than solid steel; docs/frame.md). Brackets stay rigid.

    Parameters
    ----------
    factor : float
        Stiffness factor on solid steel, (0, 10]; 10 is the former stiff default.
    """
    if not 0.0 < factor <= 10.0:
        raise ValueError(f"segmented_magnets: factor = {factor!r} must be in (0, 10]")
    sec = rectangular_section(0.12, 0.12, rho=0.0).scaled(factor)
    return FramePreset(f"thesis-ch5-segmented-{factor:g}",
                       sections=replace(THESIS_CH5_SECTIONS, magnet=sec))


PRESETS: dict[str, FramePreset] = {"thesis-ch5": FramePreset("thesis-ch5")}
for _f in (0.1, 0.03):
    PRESETS[f"thesis-ch5-segmented-{_f:g}"] = segmented_magnets(_f)
