# @package _global_
# Thesis 7.1: the original neuro-fuzzy n-step TD lateral controllers, started as the PD law,
# learning through the 10,000 s run (trials restart after a bound is crossed).
defaults:
  - override /env: docking
  - override /policy: neurofuzzy
  - override /approximator: null
  - override /model: null
  - override /learner: null
  - override /init: null

task: docking
population: 8
trials: 25          # unused by docking: the run is time-based (env.duration / env.success_time)
dtype: float64
