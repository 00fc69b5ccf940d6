"""The one-call control period (envs/driver.py): the compiled driver, its numpy
fallback, batched resets and the exact interpolation of the episode start tables."""

from __future__ import annotations

import numpy as np
import pytest

import envs
from envs.driver import REC_HEAD
from envs.episode import interp_rows
from envs.errors import ActionError
from envs.vector import BatchedTrackBrake, TrackBrakeVectorEnv

# noise, a short braking stop with a drawn deceleration, lost integrity (small
# alpha_max) and saturation (large span): every branch of the driver
CASES = {
    "noise-saturation": {"model": "single", "preset": "thesis-ch5", "sensor_noise": 1.0,
                         "u_span": 300.0, "episode_time": 0.1},
    "braking": {"model": "four-magnet-lever", "actuator": "pressure-individual",
                "preset": "thesis-ch5-lever4", "scenario": "braking", "braking_start_kmh": 10.0,
                "deceleration_range": (20.0, 40.0), "sensor_noise": 1.0},
    "lost-integrity": {"model": "single", "preset": "thesis-ch5", "alpha_max": 0.002,
                       "sensor_noise": 1.0},
}


def _run(batch: BatchedTrackBrake, n_steps: int, seed: int):
    batch.seed([seed + i for i in range(batch.num_envs)])
    batch.reset_all()
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_steps):
        a = rng.uniform(-1.5, 1.5, batch.A.shape).astype(np.float32)
        obs, rew, term, trunc, info = batch.step(a)
        out.append((obs, rew, term, trunc, {k: np.array(v) for k, v in info.items()}))
        done = np.flatnonzero(term | trunc)
        if done.size:
            batch.reset_rows(done)
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_numpy_driver_equals_compiled_driver(case):
    """The numpy version (the path without a compiler) around the same compiled kernel
    gives the compiled driver's results bit for bit."""
    kw = CASES[case]
    cc = BatchedTrackBrake(3, **kw)
    py = BatchedTrackBrake(3, **kw)
    py._drv.use_numpy()
    assert cc._drv.backend == "cc" and py._drv.backend == "numpy"
    n = 30 if case == "lost-integrity" else 80  # (a new episode every period)
    a, b = _run(cc, n, 5), _run(py, n, 5)
    ended = 0
    for (o1, r1, t1, tr1, i1), (o2, r2, t2, tr2, i2) in zip(a, b, strict=True):
        assert np.array_equal(t1, t2) and np.array_equal(tr1, tr2)
        ended += int(t1.sum() + tr1.sum())
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
        assert set(i1) == set(i2)
        for k in i1:
            assert np.array_equal(i1[k], i2[k]), k
    assert ended > 0  # the episode ends were exercised
    if case == "lost-integrity":
        assert min(float(np.min(x[4]["r_term"])) for x in a) < -10
    if case == "noise-saturation":
        assert any(x[4]["saturated"].any() for x in a)


def test_casadi_vm_kernel_with_numpy_driver_matches_compiled():
    """No compiler: the casadi VM kernel and the numpy driver (round-off apart)."""
    kw = CASES["noise-saturation"]
    cc, vm = BatchedTrackBrake(2, **kw), BatchedTrackBrake(2, **kw, use_cc=False)
    assert vm._drv.backend == "casadi"
    for (o1, r1, *_), (o2, r2, *_) in zip(_run(cc, 40, 2), _run(vm, 40, 2), strict=True):
        np.testing.assert_allclose(o1, o2, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(r1, r2, rtol=1e-8, atol=1e-10)


def test_record_rows_are_the_step_results():
    env = envs.TrackBrakeEnv(model="single", preset="thesis-ch5", sensor_noise=1.0)
    env.reset(seed=1)
    obs, r, term, trunc, info = env.step(np.array([0.3], np.float32))
    rec = dict(zip(REC_HEAD, env._drv.REC[:, 0].tolist(), strict=False))
    assert rec["reward"] == r and rec["F_B"] == info["F_B"] and rec["t"] == info["t"]
    assert rec["terminated"] == term and rec["truncated"] == trunc
    assert obs.dtype == np.float32 and obs is not env._drv.OBS32[0]
    # the returned observation is a copy: the next step does not change it
    kept = obs.copy()
    env.step(np.array([-0.3], np.float32))
    assert np.array_equal(obs, kept)


@pytest.mark.parametrize("numpy_driver", [False, True])
def test_non_finite_action_changes_no_state(numpy_driver):
    vec = BatchedTrackBrake(3, model="single", preset="thesis-ch5")
    if numpy_driver:
        vec._drv.use_numpy()
    vec.seed([0, 1, 2])
    vec.reset_all()
    X, Z, k = vec.X.copy(), vec.Z.copy(), vec.k.copy()
    a = np.zeros((3, 1), np.float32)
    a[1, 0] = np.nan
    with pytest.raises(ActionError, match=r"plant\(s\) \[1\]"):
        vec.step(a)
    assert np.array_equal(vec.X, X) and np.array_equal(vec.Z, Z)
    assert np.array_equal(vec.k, k)
    vec.step(np.zeros((3, 1), np.float32))  # and it goes on from there
    assert np.array_equal(vec.k, k + 1)


def test_batched_reset_equals_resets_one_by_one():
    kw = {"model": "single", "preset": "thesis-ch5", "sensor_noise": 1.0, "obs_stack": 2,
          "speed_range_kmh": (5.0, 25.0), "mu_levels": ("low", "mean", "high")}
    a, b = BatchedTrackBrake(4, **kw), BatchedTrackBrake(4, **kw)
    a.seed([3, 4, 5, 6])
    b.seed([3, 4, 5, 6])
    for _ in range(3):
        oa, ia = a.reset_rows([0, 2, 3])
        ob = [b.reset_one(i) for i in (0, 2, 3)]
        assert np.array_equal(oa, np.array([o for o, _ in ob]))
        assert ia == [inf for _, inf in ob]
        for name in ("X", "P", "Z", "K", "k", "n_steps", "npos", "nblock", "stack"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_vector_env_auto_reset_keeps_final_info():
    vec = TrackBrakeVectorEnv(2, model="single", preset="thesis-ch5", episode_time=0.01)
    vec.reset(seed=0)
    for _ in range(4):
        *_, info = vec.step(np.zeros((2, 1), np.float32))
    *_, info = vec.step(np.zeros((2, 1), np.float32))
    assert info["_final_info"].all()
    fi = info["final_info"][1]
    assert fi["t"] == pytest.approx(0.01) and "contract" in fi
    assert isinstance(fi["F_B"], float) and isinstance(fi["saturated"], bool)


def test_interp_rows_is_numpy_interp_bit_for_bit():
    rng = np.random.default_rng(0)
    for t in range(400):
        xp = np.sort(rng.uniform(0.0, 10.0, rng.integers(2, 90)))
        if t % 3 == 0:
            xp = np.linspace(1.3, 6.9, 81)
        fp = rng.normal(size=(len(xp), 5)) * 10.0 ** rng.uniform(-5, 5)
        x = float(rng.choice([rng.uniform(-1.0, 11.0), xp[rng.integers(len(xp))]]))
        ref = np.array([np.interp(x, xp, fp[:, j]) for j in range(fp.shape[1])])
        assert np.array_equal(interp_rows(x, xp.tolist(), fp), ref)
        assert float(interp_rows(x, xp, fp[:, 1])) == float(np.interp(x, xp, fp[:, 1]))
