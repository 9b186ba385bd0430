# @package _global_
# DeepMind Control's cartpole-swingup by continuous fitted value iteration on its design model
# (docs/fvi.md): planning only, no environment step is used to learn; the environment runs the
# greedy tests, 10 episodes each from their own reset seeds. pip install -e ".[dmc]".
defaults:
  - override /env: gym
  - override /approximator: goal_peaked
  - override /model: known
  - override /policy: value_gradient
  - override /learner: fvi
  - override /init: zero

task: ct
env:
  id: dm_control/cartpole-swingup-v0
  design: torch_ctrl.systems.dmc_cartpole.DMCCartPolePlanningDesign   # the slider's limit as a cost
population: 5
learner:
  tau_v: 2.0            # as the library's cart-pole (experiment=cartpole_fvi)
  iterations: 300
  goal_fraction: 0.25   # a quarter of the states near upright, where the balance is decided
  samples: 16384        # at 4096 the fit misses the slow cart mode and the balance drifts to the
  batch: 1024           # slider's end (docs/fvi.md#choices-measured); the same 16 minibatches an epoch
  test_every: 25
policy:
  c: 40.0               # the task's control term near upright, 20 u^2 = c u^2 / 2 (as dmc_cartpole_swingup)
  action_cost: false    # the task's reward has its own control term
logger:
  progress_every: 25
