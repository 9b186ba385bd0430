# @package _global_
# Thesis section 2.5: Q-KOHEN (Q-learning in a SOM) on the random walk, against
# Q-learning and Watkins' Q(lambda) (section 2.6) on the same seeds.
defaults:
  - /learner@compare.q_learning: q_learning
  - /learner@compare.watkins: watkins
  - override /env: random_walk
  - override /learner: q_kohen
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
