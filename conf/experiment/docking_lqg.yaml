# @package _global_
# The LQG baseline (issue 12, docs/lqg.md): LQR on the lateral error dynamics with a steady-state
# Kalman filter of the raw sensor measurement, the other loops on PD.
defaults:
  - override /env: docking
  - override /policy: lqg
  - override /approximator: null
  - override /model: null
  - override /learner: null
  - override /init: null

task: docking
population: 8
dtype: float64
