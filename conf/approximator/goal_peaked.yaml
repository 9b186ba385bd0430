# Value that peaks at the plant's goal_state by construction (cFVI, Lutter et al. 2021; docs/fvi.md):
# V(x) = V* - (z - z*)^T (L(z) L(z)^T + eps I) (z - z*), L(z) lower-triangular from a tanh MLP.
_target_: torch_ctrl.approximators.goal_peaked.GoalPeaked
hidden: [64, 64]      # widths of the tanh layers that output L(z)
eps: 0.001            # the definite part: a strict peak for every weight (0: a maximum, maybe not strict)
offset: 1.0           # the start of L's diagonal (its output bias): learners start near the bowl V* - (offset^2 + eps)|z - z*|^2
peak: null            # V* (null: tau_v x the reward rate at the goal at rest, its value where the
                      # goal is an equilibrium of the largest reward)
learn_peak: false     # true: V* is learned from there (worse on the pendulum, where it drifts;
                      # better on the cart-pole: experiment=cartpole_fvi; docs/fvi.md)
learning:             # learner=ct_td settings this approximator works with (learner.* defaults)
  eta_v: 0.3
  normalise: vario_eta
