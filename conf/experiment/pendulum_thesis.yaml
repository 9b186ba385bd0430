# @package _global_
# Thesis chapter 5: pendulum swing-up, NRBF 15x15 value function (the root default; learner=fvi
# takes its goal-peaked value), known model,
# tau_v = 1, kappa = 0.1, c = 0.1, eta_v = 50, dt = 0.02, tau_n = 0.5, sigma_0 = 0.5.
defaults:
  - override /env: pendulum
  - override /model: known
  - override /policy: value_gradient
  - override /learner: ct_td
  - override /init: zero

task: ct
population: 4
trials: ${oc.select:model.trials,20}  # 20; a learned model's own (model=nrbf: 50, docs/pendulum.md)
