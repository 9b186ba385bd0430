# @package _global_
# Gymnasium's Pendulum-v1 learned from its own transitions (issue 32; docs/fvi.md#models-fitted-
# to-data): no design model, no shaped start. Every iteration each learner runs one 200-step
# episode (until trainer.env_steps), the fitted model and reward are refit, and the value is
# planned on them; the greedy test is 10 episodes from their own reset seeds.
defaults:
  - override /env: gym
  - override /approximator: mlp
  - override /model: fitted
  - override /policy: value_gradient
  - override /learner: fvi
  - override /init: zero

task: ct
env:
  id: Pendulum-v1
population: 5
trainer:
  env_steps: 3000       # 15 episodes of interaction per learner (issue 32's budget)
learner:
  iterations: 30        # the last 15 plan on the final model
  test_every: 5
policy:
  c: 1.0                # as experiment=gym_pendulum: near bang-bang
logger:
  progress_every: 5
