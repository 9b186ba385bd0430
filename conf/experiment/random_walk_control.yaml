# @package _global_
# Every control learner on the random walk, same seeds: Watkins' Q(lambda) against Q-learning,
# Sarsa(lambda) and Peng's Q(lambda) (the last two are beyond the thesis's scope).
defaults:
  - /learner@compare.q_learning: q_learning
  - /learner@compare.sarsa_lambda: sarsa_lambda
  - /learner@compare.peng: peng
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
