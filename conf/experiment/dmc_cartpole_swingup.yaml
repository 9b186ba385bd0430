# @package _global_
# DeepMind Control's cartpole-swingup through shimmy (docs/gym.md; pip install -e ".[dmc]"): the
# CT learner with a learned control-affine model on (x, theta, v, omega) from the observation
# (x, cos, sin, v, omega); dt 0.01 s, 1000-step episodes, reward rate r / dt in [0, 100]. The
# value starts as the LQR value of the preset's design model (env.design: cartpole.xml in closed
# form); the learned model starts from zero. Results: docs/gym.md ("The LQR start").
defaults:
  - override /env: gym
  - override /approximator: nrbf
  - override /model: affine
  - override /policy: value_gradient
  - override /learner: ct_td
  - override /init: lqr

task: ct
env:
  id: dm_control/cartpole-swingup-v0
  grids:
    value: [7, 15, 7, 15]       # (x, theta, v, omega)
    affine_model: [3, 7, 3, 5]
population: 5
trials: 20
learner:
  kappa: 0.5
policy:
  c: 40.0          # the greedy action (3.20) weighs u as the reward does: r / dt ~ 100 (1 - u^2 / 5)
                   # near upright, a cost 20 u^2 = 1/2 c u^2 (the learner's TD reward is the task's)
  exploration:
    v0: 0.0
    v1: 80.0
logger:
  progress_every: 1
