"""Tests of the -v1 environments: harness actuations, scenarios, sensors, contract."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs
from envs.ids import FRAME_IDS
from envs.vector import TrackBrakeVectorEnv
from plant.errors import ModelError, ParameterError
from plant.friction import MU_FIT_LEVELS
from plant.symbolic import PARAM_NAMES

# the frame ids (seconds of setup each) are tested in tests/test_envs_frame.py, the
# rest of them in the slow set
LEVER_IDS = [pytest.param(i, marks=pytest.mark.slow) if i in FRAME_IDS else i
             for i in envs.ENV_IDS]


@pytest.mark.parametrize("env_id", LEVER_IDS)
def test_seeded_determinism_every_registered_id(env_id):
    """Same seed and actions: identical observations, rewards, flags and draws; another
    seed differs (randomised episode or noise)."""
    def rollout(seed):
        env = gym.make(env_id).unwrapped
        obs, info = env.reset(seed=seed)
        rng = np.random.default_rng(5)
        out, rew = [obs], []
        for _ in range(25):
            a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
            o, r, term, trunc, _ = env.step(a)
            out.append(o)
            rew.append((r, term, trunc))
        return np.array(out), rew, info["draws"]

    o1, r1, d1 = rollout(11)
    o2, r2, d2 = rollout(11)
    assert np.array_equal(o1, o2) and r1 == r2 and d1 == d2
    o3, _, _ = rollout(12)
    assert not np.array_equal(o1, o3)


def _modal_gains(env, pattern):
    s, m = env.setup, env.setup.model
    A, B, _, _ = (np.asarray(x) for x in m.jacobians(s.op.x, s.op.u, s.op.p))
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    al = [m.state_names.index(f"alpha_{j}") for j in "ABCD"]
    best = None
    for k in range(len(lam)):
        v = V[al, k]
        v = v / v[np.argmax(np.abs(v))]
        if lam[k].imag > 0 and np.allclose(v.real, pattern, atol=0.05):
            best = k if best is None or lam[k].real > lam[best].real else best
    assert best is not None, f"no mode with pattern {pattern}"
    return W[best] @ B[:, list(s.cmd_idx)]


@pytest.mark.parametrize(("env_id", "pattern", "combo"), [
    # Design 3 (A+B, C+D): the loop-voltage difference reaches asym2 (+,+,-,-)
    ("mtb/FourLeverD3Voltage2-v1", (1, 1, -1, -1), (1, -1)),
    # original wiring (A+D, B+C): the loop-voltage difference reaches asym1 (+,-,-,+)
    ("mtb/FourLeverVoltage2-v1", (-1, 1, 1, -1), (1, -1)),
    # per-corner pressures reach asym2 with the pattern's own signs
    ("mtb/FourLeverPressure4-v1", (1, 1, -1, -1), (1, 1, -1, -1)),
])
def test_individual_actuators_reach_the_asymmetric_modes(env_id, pattern, combo):
    """A command common to all channels has no projection on an asymmetric mode
    (PBH 1e-14 relative), the pattern's combination of the channels has."""
    env = gym.make(env_id).unwrapped
    g = _modal_gains(env, pattern)
    common = abs(g.sum())
    reach = abs(np.dot(combo, g))
    assert reach > 1e6 * common and reach > 0


def test_loop_sources_equal_voltages_give_the_common_source_model():
    from plant.actuator_bases import loop_source_base
    from plant.models import get_model
    from plant.presets import preset
    from plant.symbolic import pack_params

    p = preset("thesis-ch5-lever4").replace(u_src=110.0)
    rng = np.random.default_rng(0)
    for name, design in (("four-magnet-lever", "original"), ("four-magnet-lever", "d3"),
                         ("double-parallel", "original")):
        base, common = loop_source_base(name, p, design), get_model(name, p, design)
        x = rng.normal(size=common.n_states) * 1e-3
        x[2::3] += 2e-3
        f1 = np.asarray(base.f(x, [p.u_src] * base.n_inputs, pack_params(p))).ravel()
        f0 = np.asarray(common.f(x, [p.u_src], pack_params(p))).ravel()
        np.testing.assert_allclose(f1, f0, rtol=1e-13, atol=1e-13 * np.abs(f0).max())
    with pytest.raises(ModelError, match="one electrical loop"):
        loop_source_base("double-series", p)
    with pytest.raises(ModelError, match="one electrical loop"):
        envs.TrackBrakeEnv(actuator="voltage-per-loop")


def test_contract_penalises_a_raised_mean_force_and_command():
    """At a stable speed a constant +0.5 voltage action raises the mean brake force
    above the demand: the v0 deficit reward does not see it, the contract does (force
    term and mean-command term), and the episode summary reports F_B,eq / F_dem > 1."""
    kw = dict(preset="thesis-ch5", speed_kmh=40.0, randomize={}, start_on_limit_cycle=False,
              init_noise=0.0, episode_time=0.6)
    terms = {}
    for reward in ("deficit", "contract"):
        env = envs.TrackBrakeEnv(reward=reward, **kw)
        env.reset(seed=0)
        done = False
        while not done:
            _, _, term, trunc, info = env.step(np.array([0.5], np.float32))
            done = term or trunc
        terms[reward] = info
    d, c = terms["deficit"], terms["contract"]
    assert d["F_B_mean"] > 1.05 * d["F_B_ref"]
    assert d["r_def"] == 0.0 and d["r_cmd"] == 0.0
    assert c["r_def"] == pytest.approx(-(c["F_B_mean"] / c["F_B_ref"] - 1.0), rel=1e-9)
    assert c["r_cmd"] == pytest.approx(-0.25, rel=0.02)  # mean command 0.5 span, settled
    summ = c["contract"]
    assert summ["F_B_eq_ratio"] > 1.05
    assert summ["cmd_mean_dev"]["u_cmd"] == pytest.approx(0.5, rel=1e-6)
    assert summ["F_B_demand"] == pytest.approx(c["F_B_ref"], rel=1e-12)  # constant v


def test_contract_summary_is_the_equivalent_brake_force():
    env = envs.TrackBrakeEnv(preset="thesis-ch5", scenario="braking", deceleration=20.0,
                             randomize={})
    env.reset(seed=0)
    F, v, done = [], [], False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        F.append(info["F_B"])
        v.append(env.params_vector[env.setup.v_index])
        done = term or trunc
    assert term and not trunc
    F, v = np.array(F), np.array(v)
    assert info["contract"]["F_B_eq"] == pytest.approx(np.sum(F * v) / np.sum(v), rel=1e-9)


def test_scenario_randomisation_draws():
    env = gym.make("mtb/FourLeverPressure4Braking-v1").unwrapped
    levels = {env.reset(seed=s)[1]["draws"]["mu_level"] for s in range(12)}
    assert levels == set(MU_FIT_LEVELS)
    k_level = env.params_vector[PARAM_NAMES.index("mu_k_level")]
    assert k_level in {lv.k_level for lv in MU_FIT_LEVELS.values()}
    const = gym.make("mtb/SingleVoltage-v1").unwrapped
    speeds = [const.reset(seed=s)[1]["draws"]["v_kmh"] for s in range(8)]
    assert all(5.0 <= v <= 25.0 for v in speeds) and len(set(speeds)) == 8
    dec = envs.TrackBrakeEnv(preset="thesis-ch5", scenario="braking",
                             deceleration_range=(10.0, 20.0), randomize={})
    assert dec.config.n_steps == int(np.ceil(12.0 / 10.0 / 0.002))
    for s in range(3):
        _, info = dec.reset(seed=s)
        n = int(np.ceil(12.0 / info["draws"]["deceleration"] / 0.002 - 1e-9))
        steps, done = 0, False
        while not done:
            _, _, term, trunc, _ = dec.step(np.zeros(1, np.float32))
            steps += 1
            done = term or trunc
        assert term and steps == n  # standstill ends the episode
    with pytest.raises(ParameterError, match="'e_z' does not enter model"):
        envs.TrackBrakeEnv(randomize={"e_z": (0.0, 1e-3)})
    with pytest.raises(ParameterError, match="mu_levels needs the friction fit"):
        envs.TrackBrakeEnv(mu_levels=("low",))
    with pytest.raises(ParameterError, match="mu_levels: 'slippery'"):
        envs.TrackBrakeEnv(mu_levels=("slippery",))


def test_realistic_sensors_noise_and_sample_period():
    env = gym.make("mtb/FourLeverBoth-v1", sensor_period=0.008).unwrapped
    s = env.setup
    assert s.meas_names[:4] == ("F_B_A", "F_B_B", "F_B_C", "F_B_D")
    assert {"i_AD", "i_BC", "M_bend_A", "acc_y_D", "u_conv_BC", "p_cyl_C"} <= set(
        s.meas_names)
    # noise in normalised units = SI sensor level / observation scale
    i = s.meas_names.index("F_B_A")
    assert s.obs_noise_std[i] == pytest.approx(10.0 / s.obs_scale[i])
    obs, _ = env.reset(seed=0)
    seen = [obs]
    for _ in range(8):
        seen.append(env.step(np.zeros(6, np.float32))[0])
    # sample-and-hold over 4 control periods
    assert all(np.array_equal(seen[k], seen[0]) for k in range(4))
    assert all(np.array_equal(seen[k], seen[4]) for k in range(4, 8))
    assert not np.array_equal(seen[0], seen[4])
    full = envs.TrackBrakeEnv(model="four-magnet-lever", preset="thesis-ch5-lever4",
                              actuator="pressure-individual", full_state=True)
    assert full.setup.meas_names == full.setup.model.state_names


@pytest.mark.parametrize("env_id", ["mtb/FourLeverBoth-v1",
                                    "mtb/DoubleParallelVoltage2Braking-v1"])
def test_vector_env_equals_single_envs_multi_actuator(env_id):
    kw = dict(gym.spec(env_id).kwargs, obs_delay=1, obs_stack=2, sensor_period=0.004)
    if kw["scenario"] == "braking":
        kw.update(deceleration_range=(60.0, 90.0))  # short stops of different length
    else:
        kw.update(episode_time=0.1)
    n = 3
    singles = [envs.TrackBrakeEnv(**kw) for _ in range(n)]
    vec = TrackBrakeVectorEnv(n, **kw)
    obs_s = np.array([e.reset(seed=20 + i)[0] for i, e in enumerate(singles)])
    obs_v, _ = vec.reset(seed=20)
    assert np.array_equal(obs_s, obs_v)
    rng = np.random.default_rng(0)
    na = singles[0].action_space.shape[0]
    ends = 0
    for _ in range(140):
        acts = rng.uniform(-1.2, 1.2, (n, na)).astype(np.float32)
        ov, rv, tv, trv, info = vec.step(acts)
        for i, e in enumerate(singles):
            o, r, t, tr, inf = e.step(acts[i])
            if t or tr:
                ends += 1
                assert np.array_equal(info["final_obs"][i], o)
                assert info["final_info"][i]["contract"] == inf["contract"]
                o, _ = e.reset()
            assert np.array_equal(o, ov[i]) and r == rv[i] and (t, tr) == (tv[i], trv[i])
            assert np.array_equal(inf["cmd_applied"], info["cmd_applied"][i])
    assert ends >= 3
