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

    monkeypatch.setattr(fs._calls, "cache", {})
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


def test_reduction_eliminates_positions(frame):
    """Positions whose derivative is a velocity state leave the Newton unknowns."""
    from plant.fixed_step import reduction

    m = frame[0]
    kept, part = reduction(m)
    nq = (m.n_states - 8) // 2
    assert kept.tolist() == list(range(nq, m.n_states))
    assert part[:nq].tolist() == list(range(nq, 2 * nq))
    assert np.all(part[nq:] == -1)
    single = get_model("single", BrakeParams())
    _, part_s = reduction(single)
    names = single.state_names
    assert [names[i] for i in np.flatnonzero(part_s >= 0)] == ["alpha"]
    assert names[part_s[names.index("alpha")]] == "omega"


def test_no_reduction_without_position_states():
    """A model without position/velocity pairs keeps every state (and still steps)."""
    import casadi as ca

    from plant.fixed_step import reduction
    from plant.symbolic import SymbolicModel

    x, u, p = ca.SX.sym("x", 2), ca.SX.sym("u"), ca.SX.sym("p", 1)
    m = SymbolicModel(name="decay", x=x, u=u, p=p,
                      xdot=ca.vertcat(-1e4 * (x[0] - x[1]), -x[1] + u), outputs={"y": x[0]},
                      state_names=("a", "b"), input_names=("u",), units={}, guess=ca.SX.zeros(2))
    kept, part = reduction(m)
    assert kept.tolist() == [0, 1] and np.all(part == -1)
    st = BatchedStep(m, dt=0.1, h=1e-3)
    xb = st.step(np.array([1.0, 1.0]), np.array([0.0]), np.zeros(1))
    # stiff component follows the slow one; slow one decays like exp(-t) (2nd order)
    assert xb[1] == pytest.approx(np.exp(-0.1), rel=1e-6)
    assert xb[0] == pytest.approx(xb[1], rel=1e-3)


def test_substep_length_change_refreshes_the_matrix(frame):
    """A kept iteration matrix belongs to its substep length: calls with another h (the
    last substep before a breakpoint) refresh it instead of iterating with the wrong one."""
    m, op, x0 = frame
    st = BatchedStep(m, dt=1e-3, h=1e-4)
    x = st.step(x0, op.u, op.p)
    n_jac = st.stats.jac_evals
    x1 = st.advance(x[None, :].copy(), [(op.u[None], op.u[None], op.p[None], op.p[None])],
                    3e-5)
    assert st.stats.jac_evals == n_jac + 1
    ref = BatchedStep(m, dt=3e-5, h=3e-5).step(x, op.u, op.p)
    np.testing.assert_allclose(x1[0], ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())


def test_scheduled_input_with_breakpoint_between_outputs():
    """Simulator(method="trapezoidal") with a voltage step off the output grid and a
    parameter ramp: the substeps end at the breakpoint (no first-order error from the
    jump) and the run matches tight CVODES to second order."""
    from plant.schedules import Schedule, step
    from plant.simulate import Simulator

    p = BrakeParams()
    m = get_model("single", p)
    kw = dict(inputs={"u_src": step(0.0123, 0.0, 100.0)},
              param_schedules={"v": Schedule((0.0, 0.05), (p.v, 0.5 * p.v), kind="linear")})
    ref = Simulator(m, p, rtol=1e-11, atol=1e-14, **kw).run(0.05, dt_out=4e-3)
    runs = [Simulator(m, p, method="trapezoidal", h=h, **kw).run(0.05, dt_out=4e-3)
            for h in (4e-4, 2e-4)]
    assert all(np.array_equal(r.t, ref.t) for r in runs)
    errs = [np.max(np.abs(r.x - ref.x).max(axis=0) / np.abs(ref.x).max(axis=0))
            for r in runs]
    assert errs[1] < 5e-4
    assert 3.5 < errs[0] / errs[1] < 4.5  # second order: the jump is on a substep end


def _brake(method, **kw):
    from plant.frame.manoeuvre import braking_manoeuvre
    from plant.frame.model import frame_model
    from plant.presets import preset

    p = preset("thesis-ch5-frame")
    return braking_manoeuvre(frame_model("original", p), p, method=method, **kw)[1]


def test_fast_braking_run_reproduces_cvodes_short():
    """0.6 s from the nudged braking steady state at 43.2 km/h (vibration growing):
    envelope and brake-force peak-to-peak as tight CVODES (rtol 1e-8) within 0.2 %."""
    fast = _brake("trapezoidal", t_end=0.6)
    ref = _brake("cvodes", t_end=0.6, rtol=1e-8, atol=1e-11)
    assert fast.envelope_max_N == pytest.approx(ref.envelope_max_N, rel=2e-3)
    assert fast.fb_pp_kN[">30"] == pytest.approx(ref.fb_pp_kN[">30"], rel=2e-3)
    assert fast.stop_contact_losses == ref.stop_contact_losses


def test_braking_run_default_is_the_fast_integrator():
    from plant.frame.manoeuvre import braking_manoeuvre
    from plant.frame.model import frame_model
    from plant.presets import preset

    p = preset("thesis-ch5-frame")
    res, _ = braking_manoeuvre(frame_model("original", p), p, t_end=0.02)
    assert res.info["method"] == "trapezoidal" and res.info["h"] == 1e-4


@pytest.mark.slow
def test_fast_braking_run_reproduces_tight_cvodes_8s():
    """The thesis protocol (activation, 8 s) over 3 seeds of the resting offset against
    CVODES at rtol 1e-8: onset within 1 km/h, envelope maximum and the first
    stop-contact loss within 5 %, loss count within 10 %. The run is round-off sensitive
    after the onset, so the statistics, not the trajectories, are compared."""
    seeds = [1e-3 * (1 + 1e-6 * k) for k in range(3)]
    fast = [_brake("trapezoidal", t_end=8.0, start="activation", y_rest_m=y) for y in seeds]
    ref = _brake("cvodes", t_end=8.0, start="activation", y_rest_m=seeds[0], rtol=1e-8,
                 atol=1e-11)
    onset = np.mean([s.onset_kmh for s in fast])
    env = np.mean([s.envelope_max_N for s in fast])
    loss_t = np.mean([s.stop_loss_t for s in fast])
    n_loss = np.mean([sum(s.stop_contact_losses.values()) for s in fast])
    assert abs(onset - ref.onset_kmh) <= 1.0
    assert env == pytest.approx(ref.envelope_max_N, rel=0.05)
    assert loss_t == pytest.approx(ref.stop_loss_t, rel=0.05)
    assert n_loss == pytest.approx(sum(ref.stop_contact_losses.values()), rel=0.1)


def test_compiled_rk4_loop_equals_per_substep_calls(monkeypatch):
    """The RK4 substeps in one C call (mtb_rk4) equal the generated rk4 function called
    once per substep, bit for bit, and a batch equals single plants."""

    p = BrakeParams()
    m = get_model("double-series", p)
    from plant.operating_point import find_steady_state

    op = find_steady_state(m, p)
    rng = np.random.default_rng(5)
    X = op.x * (1 + 1e-2 * rng.standard_normal((3, op.x.size)))
    st = BatchedStep(m, dt=2e-3, h=2.5e-4, method="rk4")
    assert st.calls.rk4 is not None
    Xb = st.step(X, op.u, op.p)
    singles = [BatchedStep(m, dt=2e-3, h=2.5e-4, method="rk4").step(X[k], op.u, op.p)
               for k in range(3)]
    for k in range(3):
        assert np.array_equal(Xb[k], singles[k])
    monkeypatch.setattr(st.calls, "rk4", None)  # the per-substep path
    assert np.array_equal(st.step(X, op.u, op.p), Xb)


def test_rk4_simulation_with_schedule_matches_cvodes():
    """Simulator(method="rk4"): substeps end at the voltage step; fourth order."""
    from plant.schedules import step
    from plant.simulate import simulate

    p = BrakeParams()
    m = get_model("single", p)
    kw = dict(inputs={"u_src": step(0.0123, 0.0, 100.0)}, dt_out=4e-3)
    ref = simulate(m, p, 0.05, rtol=1e-12, atol=1e-14, **kw)
    errs = []
    for h in (4e-4, 2e-4):
        r = simulate(m, p, 0.05, method="rk4", h=h, **kw)
        assert np.array_equal(r.t, ref.t)
        errs.append(np.max(np.abs(r.x - ref.x).max(axis=0) / np.abs(ref.x).max(axis=0)))
    assert errs[1] < 1e-6
    assert 10.0 < errs[0] / errs[1] < 24.0
