# @package _global_
# Thesis chapter 7: ATV held 40 m behind the ISS port for 10,000 s; lateral loops under PD.
defaults:
  - override /env: docking
  - override /policy: pd
  - override /approximator: null
  - override /model: null
  - override /learner: null
  - override /init: null

task: docking
population: 8
trials: 25          # unused by docking: the run is time-based (env.duration / env.success_time)
dtype: float64
