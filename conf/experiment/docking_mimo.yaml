# @package _global_
# Beyond the thesis (8.2): one continuous-time learner for both lateral axes of each simulation
# (controller=mimo), state (e_y, de_y, e_z, de_z) normalised by the bounds, two actions through
# the value-gradient policy, NRBF 9^4 over the joint state, known model, PD-shaped start.
# Uniform 1 s rates with the exact integrator and the bound-holding setting of the per-axis
# learner (docs/docking.md: c 1.35, tau_v 30, eta_v 0.1), so the two layouts compare on the same
# seeds: python benchmarks/docking_table.py --rows CT-RL-PD-slow CT-RL-MIMO ...
defaults:
  - docking_ctrl
  - override /controller: mimo
  - override /approximator: nrbf_4d

env:
  controller_dt: 1.0
learner:
  integrator: exact
  tau_v: 30.0
  eta_v: 0.1
policy:
  c: 1.35
  exploration:
    discretisation: unit   # the thesis's Euler filter is unstable at dt >= 2 tau_n
