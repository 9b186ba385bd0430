# @package _global_
# Thesis section 2.2.2: first-visit Monte Carlo evaluation of the equiprobable policy on the random
# walk, against TD(0) (section 2.6) on the same seeds.
defaults:
  - /learner@compare.td0: td0
  - override /env: random_walk
  - override /learner: mc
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
