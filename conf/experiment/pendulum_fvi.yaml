# @package _global_
# The thesis pendulum (chapter 5's plant) by continuous fitted value iteration with a
# goal-peaked value (docs/fvi.md): 16 learners, no shaped start.
defaults:
  - override /env: pendulum
  - override /approximator: goal_peaked
  - override /model: known
  - override /policy: value_gradient
  - override /learner: fvi
  - override /init: zero

task: ct
population: 16
env:
  omega_max: 7.0        # the region the value covers and fitted value iteration samples: the
                        # swing-up passes |omega| ~ 6 rad/s (a region of 3.5 left its bootstraps
                        # on an extrapolated value: 16% mean error against the HJB grid, docs/fvi.md)
learner:
  iterations: 12
