"""Bad input gets a clear ValueError naming the field, the value and the range."""

import pytest

from plant.frame.geometry import FrameGeometry, Section
from plant.frame.presets import PRESETS, tune_sections
from plant.frame.supports import BrakingSupports, magnetic_centring_stiffness
from plant.presets import preset


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"gauge": 0.5}, r"FrameGeometry.gauge = 0.5 is outside the allowed range \(1.0, 2.0\]"),
        ({"magnet_mass": -1.0}, "FrameGeometry.magnet_mass = -1.0"),
        ({"e_x": 0.8}, "FrameGeometry.e_x = 0.8"),
        ({"e_x": float("nan")}, "FrameGeometry.e_x"),
        ({"stop_lever": 2.0}, "FrameGeometry.stop_lever = 2.0"),
        ({"n_beam_elements": 0}, "n_beam_elements = 0"),
        ({"endpiece_inset": 0.19, "magnet_length": 0.3}, "endpiece_inset"),
    ],
)
def test_bad_geometry(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FrameGeometry(**kwargs)


def test_bad_section_and_supports():
    with pytest.raises(ValueError, match=r"Section.Iz = 0.0"):
        Section(A=1e-3, Iy=1e-7, Iz=0.0, J=1e-7)
    with pytest.raises(ValueError, match=r"Section\.rho = -1"):
        Section(A=1e-3, Iy=1e-7, Iz=1e-7, J=1e-7, rho=-1.0)
    with pytest.raises(ValueError, match=r"BrakingSupports\.k_contact"):
        BrakingSupports(k_contact=0.0)
    with pytest.raises(ValueError, match="contacts"):
        BrakingSupports(contacts=("3",))
    with pytest.raises(ValueError, match="air gap"):
        magnetic_centring_stiffness(preset("thesis-ch5").replace(a_hyp0=-0.01))
    with pytest.raises(ValueError, match="bounds_factor"):
        tune_sections(PRESETS["thesis-ch5"], bounds_factor=1.0)


def test_centring_stiffness_from_table_5_1():
    # phi = 300*12/(380000 + 1e-4/(1.2566e-6*0.0036)) = 8.953e-3 Wb (3.15), a_hyp/b_hyp^2 = 21 1/m
    phi = 3600.0 / (380000.0 + 1e-4 / (1.2566e-6 * 0.0036))
    assert phi == pytest.approx(8.953e-3, rel=1e-3)
    assert magnetic_centring_stiffness() == pytest.approx(1.8604e5, rel=1e-3)
    assert magnetic_centring_stiffness(z=0.0005) < magnetic_centring_stiffness()
