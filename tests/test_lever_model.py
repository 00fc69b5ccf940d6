"""Structure of the symbolic lever models: names, power identities, steady states."""

from __future__ import annotations

import numpy as np
import pytest

from plant.errors import ModelError, SteadyStateError
from plant.linearize import linearize
from plant.models import get_model
from plant.operating_point import find_steady_state
from plant.params import BrakeParams
from plant.presets import preset
from plant.symbolic import pack_params
from tests.power_balances import assert_balances_hold

MODELS = ["single", "double-series", "double-parallel"]


@pytest.mark.parametrize("name", MODELS)
def test_statespace_carries_names(name):
    params = BrakeParams()
    model = get_model(name, params)
    sys = linearize(model, find_steady_state(model, params))
    assert sys.state_labels == list(model.state_names)
    assert sys.input_labels == ["u_src"]
    assert "F_B" in sys.output_labels and not any(n.startswith("P_") for n in sys.output_labels)
    if name == "single":
        assert model.state_names == ("alpha", "omega", "phi")
    else:
        assert model.state_names[:3] == ("alpha_A", "omega_A", "phi_A")


@pytest.mark.parametrize("name", [*MODELS])
@pytest.mark.parametrize("kappa", [0.0, 0.3])
def test_power_balances_hold_at_every_instant(name, kappa):
    """Each subsystem's power terms add up to zero at any state (identities of the model)."""
    params = preset("thesis-ch5").replace(kappa=kappa) if kappa else BrakeParams()
    model = get_model(name, params)
    p = pack_params(params)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.normal(size=model.n_states) * np.tile([3e-3, 0.5, 2e-3], model.n_states // 3)
        x[2::3] += 6e-3
        y = model.output_values(x, [rng.uniform(50, 150)], p)
        assert_balances_hold(y)


def test_double_parallel_is_two_single_models():
    """With 2 c_x b^2 = c_rot the parallel model's eigenvalues are the single's, twice."""
    params = BrakeParams()
    ev1 = np.sort_complex(np.linalg.eigvals(
        linearize(get_model("single"), find_steady_state(get_model("single"), params)).A))
    m2 = get_model("double-parallel")
    ev2 = np.sort_complex(np.linalg.eigvals(linearize(m2, find_steady_state(m2, params)).A))
    np.testing.assert_allclose(ev2[::2], ev1, rtol=1e-7)
    np.testing.assert_allclose(ev2[1::2], ev1, rtol=1e-7)


def test_brake_force_at_steady_state_is_friction():
    """At rest F_B = mu F_A,z (no inertial term); F_A,z = phi^2/(mu0 A)."""
    params = BrakeParams()
    op = find_steady_state(get_model("single"), params)
    phi = op.state("phi")
    F_Az = phi**2 / (params.mu0 * params.A)
    assert op.outputs["F_Az"] == pytest.approx(F_Az)
    assert op.outputs["F_B"] == pytest.approx(params.mu_G * F_Az)
    assert op.outputs["i"] == pytest.approx(params.u_src / params.R_el)


def test_unknown_model_and_design():
    with pytest.raises(ModelError, match="model 'triple' is unknown"):
        get_model("triple")
    with pytest.raises(ModelError, match="no design variants"):
        get_model("single", BrakeParams(), design="d3")


def test_no_steady_state_is_reported():
    """Standstill without regularisation (v = 0, v_eps = 0): friction direction undefined."""
    params = BrakeParams(v=0.0, v_eps=0.0)
    with pytest.raises(SteadyStateError, match="no steady state of model 'single'"):
        find_steady_state(get_model("single"), params)
    # With the regularisation the standstill steady state exists.
    op = find_steady_state(get_model("single"), params.replace(v_eps=0.05))
    assert np.isfinite(op.x).all()
