# @package _global_
# The cart-pole swing-up (docs/plants.md's plant) by continuous fitted value iteration with a
# goal-peaked value (docs/fvi.md): 16 learners, no shaped start, a greedy test every iteration.
defaults:
  - override /env: cartpole
  - override /approximator: goal_peaked
  - override /model: known
  - override /policy: value_gradient
  - override /learner: fvi
  - override /init: zero

task: ct
population: 16
env:
  track_cost: 0.5       # r = cos(theta) - 0.5 (x / track)^2: keeps the cart mid-track (the roll-outs
                        # run on past the track's end: learner.failures=ignore)
learner:
  tau_v: 2.0            # the swing-up takes seconds: a longer horizon than the pendulum's 1 s
  iterations: 40
  goal_fraction: 0.25   # a quarter of the states near upright, where the balance is decided
approximator:
  learn_peak: true      # V* learned from tau_v rho(goal, 0) = 2: the last 20 iterations' tests
                        # held 0.98 against 0.91 with V* fixed (seeds 0-15; docs/fvi.md)
policy:
  c: 0.03               # the TD preset's action cost weight (experiment=cartpole_swingup)
logger:
  progress_every: 5
