# @package _global_
# Cart-pole swing-up (Doya 2000, the cart-pole task): 4-D NRBF 7x7x15x15 over (x, v, theta,
# omega), known model, 16 learners, the value started as the LQR value at upright. Results and
# the choice of each parameter: docs/plants.md ("The LQR start"; the zero start before it).
defaults:
  - override /env: cartpole
  - override /approximator: nrbf
  - override /model: known
  - override /policy: value_gradient
  - override /learner: ct_td
  - override /init: lqr     # the value starts as the LQR value at upright (docs/plants.md)

task: ct
population: 16
trials: 300
env:
  track_cost: 0.5   # r = cos(theta) - 0.5 (x / track)^2: the LQR start then holds the cart mid-track
learner:
  kappa: 0.5
  early_stop: false  # train all 300 trials: the headline is the greedy test after training (docs/fvi.md)
policy:
  c: 0.03
  exploration:
    discretisation: unit   # unit-variance noise: the swing-up is learned from it (docs/plants.md)
logger:
  progress_every: 10
  checkpoint_every: 50
