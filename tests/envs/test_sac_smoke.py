"""Stable-Baselines3's SAC trains on both environments for a few hundred steps (a smoke test; the
comparison itself is benchmarks/vs_sac.py, outside CI): what it learns from are the environment's
own transitions, reproduced by the seed, and it learns from them."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import SAC

import torch_ctrl.envs as envs


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_sac_learns_from_each_envs_own_transitions(env_id):
    model = SAC("MlpPolicy", gym.make(env_id), seed=0, learning_starts=50, batch_size=32,
                policy_kwargs={"net_arch": [16, 16]}, verbose=0)
    before = [p.detach().clone() for p in model.actor.parameters()]
    model.learn(150)
    buffer = model.replay_buffer
    # the same actions from the same seed give the transitions SAC stored, trial ends included
    # (the docking's random actions cross its bounds: its unseeded resets go on from the seed)
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    for i in range(buffer.size()):
        np.testing.assert_array_equal(buffer.observations[i, 0], obs)
        obs, reward, terminated, truncated, _ = env.step(
            model.policy.unscale_action(buffer.actions[i, 0]))
        assert buffer.rewards[i, 0] == np.float32(reward)
        np.testing.assert_array_equal(buffer.next_observations[i, 0], obs)
        assert bool(buffer.dones[i, 0]) == (terminated or truncated)
        assert bool(buffer.timeouts[i, 0]) == (truncated and not terminated)
        if terminated or truncated:
            obs, _ = env.reset()
    after = list(model.actor.parameters())
    assert all(torch.isfinite(p).all() for p in after)
    assert any(not torch.equal(a, b) for a, b in zip(before, after))     # gradient steps taken
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action.astype(np.float32))
