"""Stable-Baselines3's SAC trains on both environments for a few hundred steps (a smoke test; the
comparison itself is benchmarks/vs_sac.py, outside CI)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import SAC

import torch_ctrl.envs as envs


@pytest.mark.parametrize("env_id", envs.ENV_IDS)
def test_sac_learns_a_few_steps_on_each_env(env_id):
    env = gym.make(env_id)
    model = SAC("MlpPolicy", env, seed=0, learning_starts=50, batch_size=32,
                policy_kwargs={"net_arch": [16, 16]}, verbose=0)
    model.learn(150)
    assert model.num_timesteps == 150 and model.replay_buffer.size() == 150
    obs, _ = env.reset(seed=1)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action.astype(np.float32))
