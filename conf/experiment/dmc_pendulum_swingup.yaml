# @package _global_
# DeepMind Control's pendulum-swingup through shimmy (docs/gym.md; pip install -e ".[dmc]"): the
# CT learner with a learned control-affine model on (theta, omega) from the observation
# (cos, sin, omega); dt 0.02 s, 1000-step episodes, reward rate r / dt in [0, 50].
# Untuned: a starting point (docs/gym.md).
defaults:
  - override /env: gym
  - override /approximator: nrbf
  - override /model: affine
  - override /policy: value_gradient
  - override /learner: ct_td
  - override /init: zero

task: ct
env:
  id: dm_control/pendulum-swingup-v0
  grids:
    value: [15, 15]        # (theta, omega)
    affine_model: [5, 5]
population: 4
trials: 20
learner:
  kappa: 0.5
policy:
  c: 10.0
  exploration:
    v0: 0.0
    v1: 80.0
logger:
  progress_every: 1
