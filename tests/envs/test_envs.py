"""Gymnasium environments: both API checkers, the thesis trial rules, and the population vector
environments equal to Gymnasium's own ``SyncVectorEnv`` in same-step autoreset mode."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import torch_ctrl.envs as envs
from torch_ctrl.envs.docking import DockingLateralEnv, DockingLateralVectorEnv, loop_pd
from torch_ctrl.envs.pendulum import PendulumSwingUpEnv, PendulumSwingUpVectorEnv
from torch_ctrl.errors import ConfigError
from torch_ctrl.systems.pendulum import Pendulum

VARIANTS = [(i, {}) for i in envs.ENV_IDS] + [(envs.ENV_IDS[1], {"axes": "z"}),
                                             (envs.ENV_IDS[0], {"start": "random"})]


@pytest.mark.parametrize("env_id,kwargs", VARIANTS)
def test_registered_envs_pass_gymnasium_and_sb3_checkers(env_id, kwargs):
    env = gym.make(env_id, **kwargs).unwrapped
    check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=True)
    obs, _ = env.reset(seed=0)
    obs2, r, term, trunc, info = env.step(env.action_space.sample())
    assert obs.dtype == np.float32 and env.observation_space.contains(obs2)
    assert type(r) is float and type(term) is bool and type(trunc) is bool
    assert env.action_space.low.min() == -1 and env.action_space.high.max() == 1


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_make_vec_builds_the_population_vector_env(env_id):
    vec = gym.make_vec(env_id, 4, vectorization_mode="vector_entry_point")
    assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    obs, _ = vec.reset(seed=3)
    assert obs.shape == (4, *vec.single_observation_space.shape) and obs.dtype == np.float32
    obs, r, term, trunc, _ = vec.step(vec.action_space.sample())
    assert vec.observation_space.contains(obs)
    assert r.dtype == np.float64 and term.dtype == bool and trunc.dtype == bool


def _compare_with_sync(vec, singles, steps: int, seed: int = 5) -> dict[str, int]:
    """Step the population env and a SyncVectorEnv of single envs with the same actions;
    every output must agree exactly. Returns how many trials ended each way."""
    sync = SyncVectorEnv(singles, autoreset_mode=AutoresetMode.SAME_STEP)
    o1, _ = vec.reset(seed=seed)
    o2, _ = sync.reset(seed=seed)
    np.testing.assert_array_equal(o1, o2)
    rng = np.random.default_rng(0)
    ends = {"terminated": 0, "truncated": 0}
    for _ in range(steps):
        a = rng.uniform(-1, 1, vec.action_space.shape).astype(np.float32)
        o1, r1, te1, tr1, i1 = vec.step(a)
        o2, r2, te2, tr2, i2 = sync.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(te1, te2)
        np.testing.assert_array_equal(tr1, tr2)
        ended = te1 | tr1
        if ended.any():
            np.testing.assert_array_equal(i1["_final_obs"], i2["_final_obs"])
            for i in np.flatnonzero(ended):
                np.testing.assert_array_equal(i1["final_obs"][i], i2["final_obs"][i])
                for key, value in i2["final_info"].items():
                    if not key.startswith("_"):
                        np.testing.assert_array_equal(i1["final_info"][key][i], value[i])
        ends["terminated"] += int(te1.sum())
        ends["truncated"] += int(tr1.sum())
    return ends


def test_pendulum_vector_env_equals_sync_vector_env_of_single_envs():
    spec = Pendulum(trial_time=0.6, over_rotation=1.0, penalty_time=0.1)  # both end kinds soon
    vec = PendulumSwingUpVectorEnv(3, start="random", system=spec)
    singles = [lambda: PendulumSwingUpEnv(start="random", system=spec) for _ in range(3)]
    ends = _compare_with_sync(vec, singles, steps=200)
    assert ends["terminated"] > 0 and ends["truncated"] > 0


def test_docking_vector_env_equals_sync_vector_env_of_single_envs():
    short = {"success_time": 20.0}
    vec = DockingLateralVectorEnv(3, overrides=short)
    singles = [lambda: DockingLateralEnv(overrides=short) for _ in range(3)]
    ends = _compare_with_sync(vec, singles, steps=150)
    assert ends["terminated"] > 0 and ends["truncated"] > 0


def test_pendulum_trial_rules_of_the_thesis():
    env = PendulumSwingUpEnv()
    obs, info = env.reset(seed=0)
    np.testing.assert_allclose(obs, [-1.0, 0.0, 0.0], atol=1e-6)      # (pi, 0): hanging down
    rewards, n = [], 0
    while True:                       # full torque along omega: pumps energy, over-rotates
        obs, r, term, trunc, info = env.step(np.array([1.0 if obs[2] >= 0 else -1.0],
                                                      np.float32))
        rewards.append(r)
        n += 1
        if term or trunc:
            break
    assert term and not trunc
    assert abs(info["state"][0]) > 5 * math.pi
    assert rewards[-50:] == [-1.0] * 50             # the terminal second: r = -1 for 1 s
    assert math.isclose(info["return"], 0.02 * sum(rewards), rel_tol=1e-12)
    assert math.isclose(info["duration"], 0.02 * n)
    env.reset()
    for n in range(1, 2000):                        # no torque: hangs for the 20 s
        _, _, term, trunc, info = env.step(np.zeros(1, np.float32))
        if term or trunc:
            break
    assert trunc and not term and n == 1000 and info["t_up"] == 0.0 and not info["success"]


def test_docking_pd_agent_succeeds_and_the_simulation_goes_on():
    """An agent applying the lateral PD law to its observation keeps the chaser inside the bounds
    for 400 s (truncated, success); reset() then continues the same simulation."""
    env = DockingLateralEnv()
    p = env.params
    pd = loop_pd(p, torch.full((6,), p.thrust_max, dtype=torch.float64))
    kp, kd = float(pd.kp[1]), float(pd.kd[1])
    obs, info = env.reset(seed=0)
    for n in range(1, 1000):
        e, e_d = obs[0::2] * p.error_bound, obs[1::2] * p.rate_bound
        obs, r, term, trunc, info = env.step(((kp * e + kd * e_d) / p.thrust_max).clip(-1, 1))
        if term or trunc:
            break
    assert trunc and not term and info["success"] and n == 400 and info["time"] == 400.0
    assert 0 < info["rms_e_p2p"] < info["max_e_p2p"] < p.error_bound
    obs, info = env.reset()
    assert info["time"] == 400.0                    # the ISS kept moving: same simulation
    _, r, term, _, info = env.step(np.ones(2, np.float32))
    for _ in range(200):
        _, r, term, _, info = env.step(np.ones(2, np.float32))   # full thrust: leaves the bounds
        if term:
            break
    assert term and r == -25.0 and not info["success"]   # the saddle reward's penalty (7.2)


def test_docking_env_overrides_are_checked():
    with pytest.raises(ConfigError, match="env.reward"):
        DockingLateralEnv(overrides={"reward": "cubic"})
    with pytest.raises(ConfigError, match="env.no_such_key"):
        DockingLateralEnv(overrides={"no_such_key": 1})
    with pytest.raises(ValueError, match="axes"):
        DockingLateralEnv(axes="x")
