"""Batched fixed-step integration (plant.fixed_step) of the frame and the lever models."""

import numpy as np
import pytest

from plant.errors import ModelError, ParameterError
from plant.fixed_step import BatchedStep
from plant.models import get_model
from plant.params import BrakeParams


@pytest.fixture(scope="module")
def frame():
    from plant.frame.linear_modes import mode_nudge
    from plant.frame.model import frame_model
    from plant.frame.steady import frame_steady_state
    from plant.presets import preset

    p = preset("thesis-ch5-frame").replace(v=20 / 3.6)
    m = frame_model("original", p)
    op = frame_steady_state(m, p)
    return m, op, op.x + mode_nudge(m, op, "asym2", 1e-4)


def test_batched_frame_step_equals_single_steps_bit_for_bit(frame):
    m, op, x0 = frame
    rng = np.random.default_rng(4)
    n = 5
    X = x0 + 1e-6 * np.abs(x0) * rng.standard_normal((n, x0.size))
    U = np.tile(op.u, (n, 1)) * (1 + 0.05 * rng.standard_normal((n, 1)))
    P = np.tile(op.p, (n, 1))
    P[:, 0] *= 1 + 0.01 * rng.standard_normal(n)  # a parameter per frame
    batch = BatchedStep(m, dt=2e-3, h=1e-4)
    singles = [BatchedStep(m, dt=2e-3, h=1e-4) for _ in range(n)]
    Xb, Xs = X.copy(), [X[k].copy() for k in range(n)]
    for _ in range(3):
        Xb = batch.step(Xb, U, P)
        Xs = [s.step(x, U[k], P[k]) for k, (s, x) in enumerate(zip(singles, Xs))]
    for k in range(n):
        assert np.array_equal(Xb[k], Xs[k])
    assert batch.stats.steps == 3 * 20 * n


def test_frame_step_matches_tight_cvodes(frame):
    """0.05 s along the asym2 nudge: h = 1e-4 s is within 1e-3 of the deviation."""
    from plant.simulate import Simulator

    m, op, x0 = frame
    sim = Simulator(m, op.params, rtol=1e-10, atol=1e-13)
    ref = sim.run(0.05, x0, dt_out=0.05).x[-1]
    st = BatchedStep(m, dt=1e-2, h=1e-4)
    x = x0.copy()
    for _ in range(5):
        x = st.step(x, op.u, op.p)
    dev = np.abs(ref - op.x).max()
    assert np.abs(x - ref).max() < 1e-3 * dev
    # halving h reduces the error about four-fold (second order)
    st2 = BatchedStep(m, dt=1e-2, h=5e-5)
    x2 = x0.copy()
    for _ in range(5):
        x2 = st2.step(x2, op.u, op.p)
    ratio = np.abs(x - ref).max() / np.abs(x2 - ref).max()
    assert 2.5 < ratio < 6.0


def test_frame_stays_at_its_steady_state(frame):
    m, op, _ = frame
    x = BatchedStep(m, dt=5e-3, h=1e-4).step(op.x, op.u, op.p)
    assert np.abs(x - op.x).max() < 1e-9 * np.abs(op.x).max()


def test_vm_fallback_equals_compiled(frame, monkeypatch):
    m, op, x0 = frame
    a = BatchedStep(m, dt=1e-3, h=1e-4).step(x0, op.u, op.p)
    import plant.fixed_step as fs

    monkeypatch.setattr(fs, "_CALLS", {})
    monkeypatch.setenv("MTBCTL_COMPILE", "0")
    st = BatchedStep(m, dt=1e-3, h=1e-4)
    assert st.backend == "casadi"
    b = st.step(x0, op.u, op.p)
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12 * np.abs(a).max())


@pytest.mark.parametrize("method", ["rk4", "trapezoidal"])
def test_lever_model_step_against_cvodes(method):
    from plant.operating_point import find_steady_state
    from plant.simulate import Simulator

    p = BrakeParams()
    m = get_model("double-series", p)
    op = find_steady_state(m, p)
    x0 = op.x * (1 + 1e-2 * np.sign(np.arange(op.x.size) % 3 - 1))
    ref = Simulator(m, p, rtol=1e-11, atol=1e-14).run(0.1, x0, dt_out=0.1).x[-1]
    st = BatchedStep(m, dt=2e-3, h=5e-4, method=method)
    x = x0.copy()
    for _ in range(50):
        x = st.step(x, op.u, op.p)
    tol = 1e-5 if method == "rk4" else 1.5e-2
    assert np.abs(x - ref).max() < tol * np.abs(ref - op.x).max()


def test_bad_arguments():
    m = get_model("single", BrakeParams())
    with pytest.raises(ModelError, match="unknown"):
        BatchedStep(m, dt=1e-3, method="euler")
    with pytest.raises(ParameterError, match="dt > 0"):
        BatchedStep(m, dt=0.0)
    st = BatchedStep(m, dt=1e-3)
    with pytest.raises(ParameterError, match="expected shape"):
        st.step(np.zeros((2, m.n_states)), np.zeros((3, 1)), np.zeros(60))


def _brake(method, **kw):
    from plant.frame.manoeuvre import braking_manoeuvre
    from plant.frame.model import frame_model
    from plant.presets import preset

    p = preset("thesis-ch5-frame")
    return braking_manoeuvre(frame_model("original", p), p, method=method, **kw)[1]


def test_fast_braking_run_reproduces_cvodes_short():
    """0.6 s from the nudged braking steady state at 43.2 km/h (vibration growing):
    envelope and brake-force peak-to-peak as CVODES (rtol 1e-6) within 1 %."""
    fast = _brake("trapezoidal", t_end=0.6)
    ref = _brake("cvodes", t_end=0.6)
    assert fast.envelope_max_N == pytest.approx(ref.envelope_max_N, rel=0.01)
    assert fast.fb_pp_kN[">30"] == pytest.approx(ref.fb_pp_kN[">30"], rel=0.01)
    assert fast.stop_contact_losses == ref.stop_contact_losses


@pytest.mark.slow
def test_fast_braking_run_reproduces_cvodes_8s():
    """The thesis protocol (activation, 8 s): onset within 1 km/h, envelope maximum within
    5 % of CVODES (rtol 1e-6); the run is round-off sensitive after the onset, so the
    statistics, not the trajectories, are compared."""
    fast = _brake("trapezoidal", t_end=8.0, start="activation")
    ref = _brake("cvodes", t_end=8.0, start="activation")
    assert abs(fast.onset_kmh - ref.onset_kmh) <= 1.0
    assert fast.envelope_max_N == pytest.approx(ref.envelope_max_N, rel=0.05)
