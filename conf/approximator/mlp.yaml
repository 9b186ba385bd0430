# Value function: tanh MLP (appendix C); periodic inputs encoded as cos/sin.
_target_: torch_ctrl.approximators.MLP
hidden: [64, 64]      # widths of the tanh hidden layers
output_init: zero     # zero: V starts at 0 like the thesis NRBF; uniform: like hidden layers
output_scale: 1.0     # output multiplier
skip: false           # true: add a linear map of the encoded input to the output (starts at 0)
learning:             # learner settings this approximator works with (learner.* defaults)
  eta_v: 0.3           # with vario_eta: step in units of gradient RMS (docs/mlp.md)
  normalise: vario_eta
