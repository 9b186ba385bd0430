# @package _global_
# Thesis section 2.6: one-step Q-learning on the random walk.
defaults:
  - override /env: random_walk
  - override /learner: q_learning
  - override /approximator: null
  - override /model: null
  - override /policy: null
  - override /init: null

task: random_walk
population: 100
trials: 1000
dtype: float64
rms_tolerance: 0.01  # "converged": RMS error to the exact table below this, for good
logger:
  progress_every: 250
  checkpoint_every: 0
