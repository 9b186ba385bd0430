# @package _global_
# The cart-pole swing-up learned from its own trials (issue 32; docs/fvi.md#models-fitted-to-data):
# experiment=cartpole_fvi's planner on a model fitted to the learners' transitions, no model
# given (the reward r = cos(theta) - 0.5 (x / track)^2 is the plant's). Each iteration every
# learner runs one 20 s trial from hanging at rest, until 30 trials' worth of steps (600 s).
defaults:
  - override /env: cartpole
  - override /approximator: goal_peaked
  - override /model: fitted
  - override /policy: value_gradient
  - override /learner: fvi
  - override /init: zero

task: ct
population: 16
env:
  track_cost: 0.5       # as experiment=cartpole_fvi
trainer:
  env_steps: 30000      # 30 trials of 20 s at dt 0.02 (a trial that leaves the track is shorter)
learner:
  tau_v: 2.0            # as experiment=cartpole_fvi
  iterations: 50        # the last ones plan on the final model
  goal_fraction: 0.25
  test_every: 5
approximator:
  learn_peak: false     # V* fixed at tau_v rho(goal, 0): 13 of 16 held; learned (experiment=
                        # cartpole_fvi's choice) 11 of 16 (docs/fvi.md; both drift late)
policy:
  c: 0.03
logger:
  progress_every: 5
