# Learned control-affine model f^(x, u) = a(x) + b(x) u: two NRBF 15x15 over x (gain b(x) direct).
kind: affine
eta_m: 100.0          # the gain update sees (u/u_max)^2 on top of the drift's: 500 diverges
network:
  _target_: torch_ctrl.approximators.NRBF
  counts: [15, 15]
  width: 1.0
  init_scale: 0.0
