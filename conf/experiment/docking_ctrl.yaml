# @package _global_
# Thesis 7.2-7.3: the continuous-time value-gradient learner of chapter 3 on each lateral axis
# (tau_v 1, kappa 0.1, c 0.1, eta_v 50, dt 0.02 as the pendulum), NRBF 15x15 over the
# normalised errors, known model, started as the lateral PD law (section 7.3's proposal).
# The thesis's own start: init=random policy.squash=atan.
defaults:
  - override /env: docking
  - override /approximator: nrbf
  - override /model: known
  - override /policy: value_gradient
  - override /learner: ct_td
  - override /init: pd
  - override /controller: per_axis

task: docking
population: 8
dtype: float64
env:
  controller_dt: 0.02   # the thesis: controller 0.02 s, sensor and plant 1 s
policy:
  squash: clip
  exploration:
    v0: -5.0            # per axis allowed ([y, z]); sigma = sigma_0 at V <= v0 ...
    v1: 0.0             # ... and 0 at V >= v1 (eq. 3.38)
learner:
  test_trial: false
