# @package _global_
# Thesis section 2.6: TD(0) evaluation of the equiprobable policy on the random walk.
defaults:
  - override /env: random_walk
  - override /learner: td0
  - override /approximator: null
  - override /model: null
  - override /policy: null
  - override /init: null

task: random_walk
population: 100     # independent learners (seeds seed .. seed+99); the thesis ran one
trials: 1000        # episodes per learner
dtype: float64
rms_tolerance: 0.01  # "converged": RMS error to the exact table below this, for good
logger:
  progress_every: 250
  checkpoint_every: 0
