"""Tests of the gymnasium track-brake environments (envs/)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import envs
from envs.errors import ActionError
from envs.ids import FRAME_IDS
from envs.vector import TrackBrakeVectorEnv, make_sb3_vec_env
from plant.errors import ModelError, ParameterError
from plant.metrics import vibration

# the frame ids (seconds of setup each) are tested in tests/test_envs_frame.py, the
# rest of them in the slow set
LEVER_IDS = [pytest.param(i, marks=pytest.mark.slow) if i in FRAME_IDS else i
             for i in envs.ENV_IDS]


@pytest.mark.parametrize("env_id", LEVER_IDS)
def test_check_env_every_registered_id(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=False)
    assert env.spec.max_episode_steps == env.unwrapped.config.n_steps
    assert env.spec.namespace == "mtb" and env.spec.version in (0, 1)


def _rollout(env, seed, n, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for k in range(n):
        obs, r, term, trunc, _ = env.step(actions[k])
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            obs, _ = env.reset()
    return np.array(out), np.array(rewards)


def test_seeded_determinism_and_randomisation():
    rng = np.random.default_rng(1)
    acts = rng.uniform(-1, 1, (300, 1)).astype(np.float32)
    e1, e2 = gym.make("mtb/SingleVoltage-v0"), gym.make("mtb/SingleVoltage-v0")
    e1, e2 = e1.unwrapped, e2.unwrapped
    o1, r1 = _rollout(e1, 7, 300, acts)
    o2, r2 = _rollout(e2, 7, 300, acts)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    o3, _ = _rollout(e2, 8, 300, acts)
    assert not np.array_equal(o1, o3)
    # domain randomisation: the friction slope and mu_G are drawn per episode
    d = [e1.reset(seed=s)[1]["draws"] for s in range(5)]
    k_mu = [x["k_mu"] for x in d]
    assert len(set(k_mu)) == 5 and all(-0.024 <= k <= -0.016 for k in k_mu)


@pytest.mark.parametrize("env_id", ["mtb/SingleVoltage-v0", "mtb/DoublePressure-v0",
                                    "mtb/FourVoltage-v0"])
def test_vector_env_equals_single_envs(env_id):
    kw = dict(gym.spec(env_id).kwargs, obs_noise=0.05, obs_delay=2, obs_stack=3,
              episode_time=0.2)
    n = 3
    singles = [envs.TrackBrakeEnv(**kw) for _ in range(n)]
    vec = TrackBrakeVectorEnv(n, **kw)
    obs_s = np.array([e.reset(seed=10 + i)[0] for i, e in enumerate(singles)])
    obs_v, _ = vec.reset(seed=10)
    assert np.array_equal(obs_s, obs_v)
    rng = np.random.default_rng(0)
    for _ in range(250):  # crosses an episode end (100 steps) twice: auto-reset
        acts = rng.uniform(-1.2, 1.2, (n, 1)).astype(np.float32)
        ov, rv, tv, trv, info = vec.step(acts)
        for i, e in enumerate(singles):
            o, r, t, tr, inf = e.step(acts[i])
            if t or tr:
                assert np.array_equal(info["final_obs"][i], o)
                o, _ = e.reset()
            assert np.array_equal(o, ov[i]) and r == rv[i] and (t, tr) == (tv[i], trv[i])
            assert inf["r_vib"] == info["r_vib"][i]


def test_sb3_vec_env_equals_single_envs_and_braking():
    kw = {"scenario": "braking", "deceleration": 30.0}  # 43.2 km/h to 0 in 0.4 s
    venv = make_sb3_vec_env(2, seed=3, **kw)
    singles = [envs.TrackBrakeEnv(**kw) for _ in range(2)]
    o_s = [e.reset(seed=3 + i)[0] for i, e in enumerate(singles)]
    assert np.array_equal(np.array(o_s), venv.reset())
    n = singles[0].config.n_steps
    acts = np.zeros((2, 1), np.float32)
    for k in range(n):
        obs, rew, done, infos = venv.step(acts)
        for i, e in enumerate(singles):
            o, r, term, trunc, _ = e.step(acts[i])
            assert np.float32(r) == rew[i]
            if k == n - 1:
                # standstill ends the manoeuvre: terminated, not truncated
                assert term and not trunc and done[i]
                assert np.array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] is False
            else:
                assert not done[i] and np.array_equal(o, obs[i])


def test_make_vec_uses_the_batched_env():
    vec = gym.make_vec("mtb/SingleVoltage-v0", num_envs=4,
                       vectorization_mode="vector_entry_point")
    assert isinstance(vec, TrackBrakeVectorEnv)
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (4, 4)


def test_casadi_fallback_equals_compiled():
    a = envs.TrackBrakeEnv(use_cc=False)
    b = envs.TrackBrakeEnv(use_cc=True)
    assert a.setup.kernel.backend == "casadi"
    acts = np.random.default_rng(2).uniform(-1, 1, (50, 1)).astype(np.float32)
    oa, ra = _rollout(a, 0, 50, acts)
    ob, rb = _rollout(b, 0, 50, acts)
    np.testing.assert_allclose(oa, ob, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(ra, rb, rtol=1e-9)


def test_open_loop_limit_cycle_and_reward_matches_metrics():
    """Open loop on the limit cycle: the brake force vibrates at ~26 Hz and its mean is
    about a quarter below the steady value (docs/model_notes.md); the vibration reward equals
    the harness metric (plant.metrics.vibration RMS) for the same trajectory."""
    env = envs.TrackBrakeEnv(randomize={}, init_noise=0.0, episode_time=2.0,
                             reward="deficit", observe="legacy")
    _, info0 = env.reset(seed=0)
    F_ref = info0["F_B_ref"]
    a0 = np.zeros(1, np.float32)
    F, r_vib, r_def = [], [], []
    done = False
    while not done:
        _, r, term, trunc, info = env.step(a0)
        assert r == pytest.approx(info["r_vib"] + info["r_def"] + info["r_u"] + info["r_cmd"])
        F.append(info["F_B"])
        r_vib.append(info["r_vib"])
        r_def.append(info["r_def"])
        done = term or trunc
    F = np.array(F)
    t = env.config.dt * np.arange(1, len(F) + 1)
    half = t > 0.5  # after the running mean has settled
    rms_metric = np.sqrt(np.mean(vibration(t, F)[half] ** 2))
    rms_reward = F_ref * np.sqrt(np.mean(-np.array(r_vib)[half] / env.config.w_vib))
    assert rms_reward == pytest.approx(rms_metric, rel=0.05)
    # mean brake force on the limit cycle: ~25 % below steady (docs/model_notes.md), 2112 vs
    # 2897 N here; the deficit term is that loss relative to F_ref
    assert 0.15 < 1 - F[half].mean() / F_ref < 0.35
    assert np.mean(r_def) == pytest.approx(-(1 - F[half].mean() / F_ref), abs=0.03)
    # one frame mode near 26 Hz (thesis ch. 4: limit cycle near 25 Hz)
    f = np.fft.rfftfreq(half.sum(), env.config.dt)
    P = np.abs(np.fft.rfft(F[half] - F[half].mean()))
    assert 22 < f[np.argmax(P)] < 30


def test_start_state_and_full_state_option():
    env = envs.TrackBrakeEnv(full_state=True, start_on_limit_cycle=False, init_noise=0.0,
                             randomize={})
    obs, _ = env.reset(seed=0)
    assert obs.shape == (env.setup.model.n_states,)
    np.testing.assert_allclose(obs, 0.0, atol=1e-6)  # steady state = zero observation
    assert env.setup.meas_names == env.setup.model.state_names


def test_actuator_limits_and_saturation_reported():
    env = envs.TrackBrakeEnv(u_span=150.0)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.ones(1, np.float32))
    assert info["cmd"] == pytest.approx(250.0)
    assert info["cmd_applied"] == pytest.approx(180.0) and info["saturated"]
    env.step(np.array([5.0], np.float32))  # clipped to 1: no error


def test_bad_input_gives_clear_errors():
    env = envs.TrackBrakeEnv()
    env.reset(seed=0)
    with pytest.raises(ActionError, match=r"shape \(2,\); expected \(1,\)"):
        env.step(np.zeros(2, np.float32))
    with pytest.raises(ActionError, match="not finite"):
        env.step(np.array([np.nan], np.float32))
    with pytest.raises(ParameterError, match="unknown TrackBrakeEnv argument.*'spede'"):
        envs.TrackBrakeEnv(spede=3.0)
    with pytest.raises(ParameterError, match="unknown TrackBrakeEnv argument"):
        gym.make("mtb/SingleVoltage-v0", foo=1)
    with pytest.raises(ModelError, match="actuator 'hydraulic' is unknown"):
        envs.TrackBrakeEnv(actuator="hydraulic")
    with pytest.raises(ParameterError, match="dt = -0.001"):
        envs.TrackBrakeEnv(dt=-0.001)
    # (e_z became a BrakeParams field of the frame model; use a name that is not one)
    with pytest.raises(ParameterError, match="randomize: 'e_zz'"):
        envs.TrackBrakeEnv(randomize={"e_zz": (0.0, 1e-3)})
    with pytest.raises(ParameterError, match="actuator_params"):
        envs.TrackBrakeEnv(actuator_params={"tau": 1.0})
    vec = TrackBrakeVectorEnv(2)
    vec.reset(seed=0)
    with pytest.raises(ActionError, match=r"expected \(2, 1\)"):
        vec.step(np.zeros((3, 1)))
    with pytest.raises(ActionError, match=r"plant\(s\) \[1\]"):
        vec.step(np.array([[0.0], [np.inf]]))
    fresh = envs.TrackBrakeEnv()
    with pytest.raises(gym.error.ResetNeeded):
        fresh.step(np.zeros(1, np.float32))


def test_lost_integrity_terminates_with_penalty():
    env = envs.TrackBrakeEnv(alpha_max=0.005, randomize={})
    env.reset(seed=0)
    term = False
    for _ in range(100):
        _, r, term, trunc, info = env.step(np.zeros(1, np.float32))
        if term:
            break
    assert term and not trunc and info["r_term"] < -100 and r < -100


def test_render_rgb_array():
    env = envs.TrackBrakeEnv(render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.zeros(1, np.float32))
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    assert img.std() > 0  # something drawn
    env.close()


def test_render_human_with_agg_backend():
    env = envs.TrackBrakeEnv(render_mode="human", episode_time=0.01)
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(1, np.float32))  # draws every step, returns nothing
    assert env.render() is None
    env.close()
    with pytest.raises(ValueError, match="render_mode 'video'"):
        envs.TrackBrakeEnv(render_mode="video")


def test_compiled_once_per_configuration():
    a, b = envs.TrackBrakeEnv(), envs.TrackBrakeEnv()
    assert a.setup is b.setup and a.setup.kernel is b.setup.kernel


@pytest.mark.parametrize("actuator", ["voltage", "pressure"])
def test_double_series_asymmetric_mode_is_uncontrollable_by_a_common_command(actuator):
    """Why no policy (and no LQR) damps mtb/Double*-v0: the most unstable mode of the
    series double magnet is the asymmetric one (alpha_A = -alpha_B; docs/model_notes.md: the loop
    current stays constant in it), and a command common to both magnets (one loop
    voltage, one cylinder pressure) has zero projection on it (PBH test on the env's
    own model)."""
    env = envs.TrackBrakeEnv(model="double-series", actuator=actuator)
    s, m = env.setup, env.setup.model
    A, B, _, _ = (np.asarray(x) for x in m.jacobians(s.op.x, s.op.u, s.op.p))
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    b = B[:, s.cmd_idx[0]]
    ia, ib = m.state_names.index("alpha_A"), m.state_names.index("alpha_B")
    k = int(np.argmax(lam.real))
    assert lam[k].real > 0 and abs(lam[k].imag) / (2 * np.pi) == pytest.approx(26.8, abs=1)
    assert V[ia, k] / V[ib, k] == pytest.approx(-1.0, abs=1e-9)  # asymmetric
    scale = np.abs(W[k]).sum() * np.abs(b).sum()
    assert abs(W[k] @ b) < 1e-10 * scale
