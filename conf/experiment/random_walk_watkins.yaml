# @package _global_
# Thesis section 2.6: Watkins' Q(lambda) on the random walk, against Q-learning on the same seeds.
defaults:
  - /learner@compare.q_learning: q_learning
  - override /env: random_walk
  - override /learner: watkins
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
