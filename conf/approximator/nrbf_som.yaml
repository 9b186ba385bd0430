# Value function: NRBF whose centres a self-organising map places over the visited states
# ("dynamic clustering", thesis end of 4.3; docs/som.md). Starts as a rows x cols grid of the box.
_target_: torch_ctrl.approximators.scattered_nrbf.ScatteredNRBF
rows: 15              # lattice rows (along theta) ...
cols: 15              # ... and columns (along omega): rows * cols basis functions
width: 1.0            # sigma_j = width * (initial spacing s_j) * d_i (scalar or per dimension)
width_rule: local     # local: d_i = mean distance to the 2 nearest centres (B.9); shared: mean d_i
init_scale: 0.0       # weights start uniform in [-init_scale, init_scale]; 0: zero (thesis)
ridge: 1.0e-3         # re-fit regularisation, relative to trace(Phi^T Phi) / I (docs/som.md)
placement:            # read by torch_ctrl.som.placement.callbacks_for
  every: 1            # trials between placements (none after the last trial)
  max_samples: 500    # visited states per learner and placement (evenly subsampled)
  floor: 0.5          # share of the map's samples that are copies of the initial grid, [0, 1)
  warm_start: true    # map starts from the current centres (false: from som.init)
  som:                # the map's training, keys of the som group (docs/som.md)
    rule: batch
    lattice: rectangular
    kernel: gaussian
    init: pca         # used only when warm_start is false
    epochs: 10
    alpha: {schedule: linear, start: 0.5, end: 0.0}   # online rule only
    width: {schedule: linear, start: 1.0, end: 0.1}   # in lattice spacings
learning:             # learner settings this approximator works with (learner.* defaults)
  eta_v: 50.0
  normalise: none
