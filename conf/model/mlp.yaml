# Learned model f^(x, u): tanh MLP over (theta, omega, u).
kind: full
eta_m: 5.0
network:
  _target_: torch_ctrl.approximators.MLP
  hidden: [64, 64]
  output_init: uniform
  output_scale: 10.0       # state derivatives reach ~10 rad/s^2
