"""The flexible-frame environments (``four-magnet`` on the implicit batched step)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs
from envs.errors import ActionError
from envs.ids import FRAME_IDS
from envs.vector import TrackBrakeVectorEnv
from plant.fixed_step import BatchedStep
from plant.operating_point import find_steady_state
from plant.symbolic import PARAM_NAMES

ID = "mtb/FrameD3Voltage2-v1"
SHORT = {"episode_time": 0.06}


def _rollout(env, seed, n=20, actions=None):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(3)
    out, rew = [obs], []
    for _ in range(n):
        a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) \
            if actions is None else actions
        obs, r, term, trunc, step_info = env.step(a)
        out.append(obs)
        rew.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rew), info, step_info


def test_frame_ids_registered_with_the_harness_actuations():
    assert len(FRAME_IDS) == 6
    kw = gym.spec(ID).kwargs
    assert kw["model"] == "four-magnet" and kw["design"] == "d3"
    assert kw["actuator"] == "voltage-per-loop"
    env = gym.make(ID, **SHORT).unwrapped
    s = env.setup
    assert s.frame and s.cmd_names == ("u_cmd_AB", "u_cmd_CD")
    assert s.vib_names == ("F_B_A", "F_B_C")
    assert {"i_AB", "i_CD", "acc_y_A", "bend_rod_front"} <= set(s.meas_names)
    assert isinstance(env._stepper, BatchedStep) and env._stepper.h == pytest.approx(1e-4)


def test_frame_check_env_and_seeded_determinism():
    env = gym.make(ID, **SHORT)
    check_env(env.unwrapped, skip_render_check=True)
    o1, r1, i1, _ = _rollout(env.unwrapped, 11)
    o2, r2, i2, _ = _rollout(env.unwrapped, 11)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    assert i1["draws"] == i2["draws"]
    o3, _, i3, _ = _rollout(env.unwrapped, 12)
    assert i3["draws"] != i1["draws"] and not np.array_equal(o1, o3)


def test_frame_episode_starts_at_the_drawn_steady_state_and_keeps_the_demand():
    """The demand is the steady brake force of the drawn e_z and mu level; with the
    nominal commands held the equivalent force stays at it (the frame is stable at
    20 km/h over the drawn range: the asym2 nudge decays)."""
    env = gym.make(ID, **SHORT).unwrapped
    s = env.setup
    _obs, info = env.reset(seed=4)
    d = info["draws"]
    assert 0.0 <= d["e_z"] <= 1e-3 and d["mu_level"] in ("mean", "high")
    p = s.params.replace(e_z=d["e_z"], mu_level=d["mu_level"])
    ref = find_steady_state(s.model, p, u=s.u_nom, x0=s.op.x)
    assert info["F_B_ref"] == pytest.approx(ref.outputs["F_B"], rel=1e-6)
    assert env.params_vector[PARAM_NAMES.index("e_z")] == d["e_z"]
    nominal = np.zeros(env.action_space.shape, np.float32)
    _, _rew, _, last = _rollout(env, 4, n=200, actions=nominal)
    c = last["contract"]
    assert c["steps"] == 30
    assert abs(c["F_B_eq_ratio"] - 1.0) < 0.01
    assert all(v == 0.0 for v in c["cmd_mean_dev"].values())


def test_frame_loop_voltage_difference_moves_the_two_sides_apart():
    """Design 3: the loop difference (AB up, CD down) pulls the A/B side harder than
    the C/D side, so the two stop forces part; equal commands move both alike."""
    env = gym.make(ID, **SHORT).unwrapped
    f = {}
    for name, a in (("diff", [0.5, -0.5]), ("common", [0.5, 0.5])):
        env.reset(seed=1)
        for _ in range(30):
            _, _, _term, _trunc, _info = env.step(np.array(a, np.float32))
        y = env.measured()
        f[name] = (y[env.setup.meas_names.index("F_B_A")],
                   y[env.setup.meas_names.index("F_B_C")])
    assert abs(f["diff"][0] - f["diff"][1]) > 5 * abs(f["common"][0] - f["common"][1])


def test_frame_vector_env_equals_single_envs():
    kw = {**gym.spec(ID).kwargs, **SHORT}
    vec = TrackBrakeVectorEnv(2, **kw)
    obs, _ = vec.reset(seed=7)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (12, 2, 2)).astype(np.float32)
    vo = [obs]
    for a in acts:
        obs, *_ = vec.step(a)
        vo.append(obs)
    vo = np.array(vo)
    for i in range(2):
        env = envs.TrackBrakeEnv(**kw)
        o, _ = env.reset(seed=7 + i)
        so = [o]
        for a in acts:
            o, *_ = env.step(a[i])
            so.append(o)
        assert np.array_equal(np.array(so), vo[:, i])


def test_frame_bad_action_is_refused():
    env = gym.make(ID, **SHORT).unwrapped
    env.reset(seed=0)
    with pytest.raises(ActionError, match="not finite"):
        env.step(np.array([np.nan, 0.0], np.float32))
    with pytest.raises(ActionError, match="shape"):
        env.step(np.zeros(3, np.float32))


@pytest.mark.slow
@pytest.mark.parametrize("env_id", FRAME_IDS)
def test_check_env_every_frame_id(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    o1, r1, _, _ = _rollout(env.unwrapped, 5, n=10)
    o2, r2, _, _ = _rollout(env.unwrapped, 5, n=10)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)


def test_a_failed_frame_step_ends_only_that_plant(monkeypatch):
    """If the implicit step fails for one plant (Newton does not converge even with a
    fresh matrix), that plant loses integrity (terminated, penalty) and the others go
    on as single envs (to the Newton tolerance: their step is redone with a fresh
    iteration matrix)."""
    from plant.errors import ModelError

    original = BatchedStep.step

    def step(self, x, u, p):
        if np.any(np.atleast_2d(x)[:, 0] == 12345.0):
            raise ModelError("trapezoidal step: Newton did not converge")
        return original(self, x, u, p)

    monkeypatch.setattr(BatchedStep, "step", step)
    kw = {**gym.spec(ID).kwargs, **SHORT}
    vec = TrackBrakeVectorEnv(2, **kw)
    vec.reset(seed=3)
    single = envs.TrackBrakeEnv(**kw)
    single.reset(seed=3)
    a = np.zeros((2, 2), np.float32)
    vec.step(a)
    single.step(a[0])
    vec.batch.X[1, 0] = 12345.0
    obs, rew, term, _trunc, info = vec.step(a)
    o0, r0, *_ = single.step(a[0])
    assert term.tolist() == [False, True]
    assert info["r_term"][1] < -1 and rew[1] < -1
    assert np.allclose(obs[0], o0, rtol=1e-5, atol=1e-5)
    assert rew[0] == pytest.approx(r0, rel=1e-6, abs=1e-9)
    assert info["final_info"][1]["r_term"] < -1
