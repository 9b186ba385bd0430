# @package _global_
# Continuous fitted value iteration (Lutter et al., ICML 2021; docs/fvi.md, every key there).
defaults:
  - override /approximator: goal_peaked   # its value (approximator=... on the command line wins)
learner:
  kind: fvi
  tau_v: 1.0            # discount time constant, s (as the TD learner's)
  iterations: 20        # value-iteration iterations
  states: uniform       # uniform: the region (and goal_fraction near the goal); rollouts: also
                        # states of greedy roll-outs of the model (cFVI's "RTDP" states)
  samples: 4096         # states per learner per iteration
  goal_fraction: 0.0    # share of the states sampled near the goal
  goal_spread: 0.1      # the near-goal box: this share of the region's half-range around the goal
  rollout_fraction: 0.5 # states=rollouts: share of the states from the roll-outs
  rollout_steps: 250    # states=rollouts: steps of each roll-out (x env.dt)
  horizon: 20           # model steps of the target's roll-out (x env.dt: 0.4 s for the pendulum)
  failures: ignore      # ignore: roll-outs run on through the plant's failures; absorb: a failed state
                        # keeps env.penalty_reward forever (worse on the cart-pole: docs/fvi.md#choices-measured)
  lam: 0.9              # lambda of the target (0: one-step value iteration)
  polyak: 1.0           # frozen value V' <- polyak V + (1 - polyak) V' each iteration (1: a copy)
  optimizer: adam       # adam | sgd
  lr: 0.003             # the fit's learning rate
  epochs: 8             # passes over the states per iteration
  batch: 256            # states per minibatch
  test_every: 1         # iterations between greedy tests on the plant (0: only after the last)
  test_episodes: ${oc.select:env.test_episodes,1}   # episodes of each greedy test: 1 from the
                        # plant's nominal start; more, each from its own seed (env=gym: 10)
  on_divergence: freeze # freeze: a diverged learner keeps its last finite weights; stop: end the run
policy:
  exploration: null     # fitted value iteration acts greedily: its states are its exploration
  action_cost: true     # the learner adds h(u) of eq. 3.19 (docs/fvi.md#the-action-cost)
