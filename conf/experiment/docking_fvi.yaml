# @package _global_
# Issue 31: continuous fitted value iteration (docs/fvi.md) plans each lateral axis's value offline
# on the known lateral error model (the per-axis learner's own model, its reward env.reward less
# the action cost), a value that peaks at zero error (approximator=goal_peaked); the 10,000 s
# docking then flies the value-gradient law of the planned value, learning and exploration off, at
# uniform 1 s rates (docs/docking_beyond.md, "Fitted value iteration").
defaults:
  - override /env: docking
  - override /approximator: goal_peaked
  - override /model: known
  - override /policy: value_gradient
  - override /learner: fvi
  - override /init: zero
  - override /controller: per_axis

task: docking
population: 8
dtype: float64
env:
  controller_dt: 1.0    # uniform 1 s rates, as the frontier's other points
policy:
  c: 1.35               # R = c / (2 u_max) per (thrust fraction)^2 = 3e-5 per N^2: LQG's default
  squash: clip          # h(u) = c u^2 / 2: the LQ problem of LQG's R (atan: the same at small u)
learner:
  tau_v: 30.0           # s, the lateral loop's time scale (the TD learner's bound-holding setting)
  iterations: 40
  state_weight: reward  # the planner's reward: env.reward (the docking learner's); error: -42 e^2
                        # alone (LQG's policy.state_weight=error, the frontier's weight, docs/lqg.md)
  samples: 2048         # states per learner per iteration (a 2-D state)
  goal_fraction: 0.25   # a quarter of them near zero error, where the docking flies (the gain at
                        # the origin: within 5 % of the fixed point's at c 1.35, 36 % without)
  plan_dt: 0.25         # the planner's model step, s (null: env.controller_dt): at the docking's
                        # 1 s the continuous-time greedy law has no stable fixed point
                        # (docs/docking_beyond.md, "Fitted value iteration")
  horizon: 40           # 10 s of roll-out per target (x learner.plan_dt)
  lr: 0.01
  test_every: 5         # the planned gain at the origin, against the fixed point's
logger:
  progress_every: 5     # planning: iterations; the docking: windows
