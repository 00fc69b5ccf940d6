"""Named parameter presets that reproduce the thesis tables.

- ``thesis-ch4``: Table 4.1 read as fixed in docs/model_notes.md (I_MG,0 = m_MG a^2 with
  m_MG = 100 kg; R_m,fe = R_m,0; z_0 = 0 so s(0) = 0.1 mm; printed damping convention;
  c_x, d_x from 2 c_x b^2 = c_rot, 2 d_x b^2 = d_rot; linear friction law; no lateral
  friction).
- ``thesis-ch5-frame``: ``thesis-ch5`` for the four-magnet frame model
  (:mod:`plant.frame.model`): e_z = 0.47 mm (Table 5.3), pick-up-welding contact
  stiffness k_weld = 6.5e7 N/m (chosen so the inward endpieces lift off in the thesis'
  mu range, Fig. 5.1; plant/frame/NOTES.md) and the lateral-friction share kappa = 1
  (full Coulomb friction along the sliding velocity; the calibration against Fig. 5.3
  ends at this bound, docs/model_notes.md).
- ``thesis-ch5``: the chapter-4 lever with the electrical and magnetic parameters of
  Tables 5.1 + 5.3 (G = 1500 1/Ohm, u_src = 120 V, A = 0.0036 m^2, R_m,0 = 380 000 A/(V s),
  D = 0.01, mean friction fit (2.3), F_cyl = 3000 N per magnet, regularised |v|).
- ``thesis-ch5-lever4``: ``thesis-ch5`` with the lateral-friction share kappa = 0.15
  calibrated for the four-magnet lever model against the Fig. 5.3 window
  (docs/lever4.md).
"""

from __future__ import annotations

from plant.errors import ParameterError, unknown_choice
from plant.params import BrakeParams
from plant.units import kmh_to_ms

__all__ = ["PRESETS", "default_preset_name", "preset"]

PRESETS: dict[str, BrakeParams] = {
    "thesis-ch4": BrakeParams(),
    "thesis-ch5": BrakeParams(
        G=1500.0,
        u_src=120.0,
        A=0.0036,
        R_m0=380_000.0,
        D=0.01,
        friction_law="fit",
        mu_level="mean",
        F_cyl=3000.0,
        v_eps=0.05,
        v=kmh_to_ms(20.0),
    ),
}
PRESETS["thesis-ch5-lever4"] = PRESETS["thesis-ch5"].replace(kappa=0.15)
PRESETS["thesis-ch5-frame"] = PRESETS["thesis-ch5"].replace(
    e_z=0.47e-3, k_weld=6.5e7, kappa=1.0,
)


def default_preset_name(model_name: str) -> str:
    """The natural preset of a model: ``thesis-ch5-frame`` for the flexible frame
    (``four-magnet``), ``thesis-ch5-lever4`` for the four-magnet lever models, else
    ``thesis-ch4`` (Table 4.1, the single and double models of chapter 4)."""
    if model_name == "four-magnet" or model_name.startswith("four-magnet-frame"):
        return "thesis-ch5-frame"
    if model_name.startswith("four-magnet"):
        return "thesis-ch5-lever4"
    return "thesis-ch4"


def preset(name: str) -> BrakeParams:
    """Return the named preset.

    Raises
    ------
    ParameterError
        If ``name`` is not a preset; the message lists the valid ones.
    """
    try:
        return PRESETS[name]
    except KeyError:
        raise unknown_choice("preset", name, PRESETS, error=ParameterError) from None
