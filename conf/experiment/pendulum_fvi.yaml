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
learner:
  iterations: 12
