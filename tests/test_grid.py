"""Parameter grids (plant.grid): packing, derived defaults, pseudo axes, bad axes."""

from __future__ import annotations

import numpy as np
import pytest

from plant.errors import ParameterError
from plant.grid import param_grid, params_at
from plant.params import BrakeParams
from plant.symbolic import PARAM_NAMES, pack_params


def test_param_grid_recomputes_derived_defaults():
    """c_x, d_x follow C_rot/D/a unless set; the d_rot axis sets D; cx_ratio sets c_x."""
    p = BrakeParams()
    g = param_grid(p, {"C_rot": [0.5, 2.0], "a": [0.1, 0.15]})
    for k in range(g.n_points):
        np.testing.assert_allclose(g.P[:, k], pack_params(params_at(g, k)), rtol=1e-14)
    ref = p.replace(C_rot=2.0, a=0.1)
    i_cx = PARAM_NAMES.index("c_x")
    i_dx = PARAM_NAMES.index("d_x")
    assert g.P[i_cx, 2] == pytest.approx(ref.c_x_eff, rel=1e-14)
    assert g.P[i_dx, 2] == pytest.approx(ref.d_x_eff, rel=1e-14)
    # user-set c_x stays fixed
    g2 = param_grid(p.replace(c_x=1e5), {"C_rot": [0.5, 2.0]})
    assert np.all(g2.P[i_cx] == 1e5)
    # d_rot axis -> D with d_rot(D) reproduced
    g3 = param_grid(p, {"d_rot": [2.0, 9.0]})
    assert params_at(g3, 1).d_rot == pytest.approx(9.0, rel=1e-12)
    g4 = param_grid(p, {"cx_ratio": [0.5, 2.0]})
    q = params_at(g4, 1)
    assert 2 * q.c_x_eff * q.b**2 / q.c_rot == pytest.approx(2.0, rel=1e-12)


def test_zipped_axes():
    p = BrakeParams()
    g = param_grid(p, {"C_rot": [1.0, 2.0, 3.0], "k_mu": [-0.1, 0.0, 0.1]}, mesh=False)
    assert g.shape == (3,)
    assert g.column("k_mu")[2] == 0.1 and g.column("C_rot")[2] == 3.0


@pytest.mark.parametrize(
    ("axes", "match"),
    [
        ({"nope": [1.0]}, "unknown axis 'nope'.*valid axes are: C_rot"),
        ({"C_rot": [-1.0, 1.0]}, "C_rot.*outside its allowed range"),
        ({"a": [np.nan]}, "non-finite"),
        ({"k_mu": []}, "non-empty"),
        ({"d_rot": [1.0], "D": [0.1]}, "choose one"),
        ({"cx_ratio": [0.0]}, "positive"),
    ],
)
def test_bad_axes(axes, match):
    with pytest.raises(ParameterError, match=match):
        param_grid(BrakeParams(), axes)
