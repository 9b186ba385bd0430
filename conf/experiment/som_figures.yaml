# @package _global_
# Thesis chapter 4, figures 4.1-4.5: maps and their principal-component projections.
# The pendulum groups stay (thesis defaults): they configure the learner whose visited states
# feed figures 4.2-4.5 when som_figures.source=pendulum.
defaults:
  - /som: batch

task: som_figures
population: 1
trials: 1            # unused: a figure run has no trials
dtype: float64
logger:
  checkpoint_every: 0  # a figure run writes no checkpoints ...
  progress_every: 0    # ... and no progress lines

som_figures:
  source: pendulum   # visited states and values: pendulum (a thesis learner's last trial) | synthetic
  pendulum_trials: 8 # trials the pendulum learner trains before its last trial is sampled
  samples: 2000      # visited states drawn from the source
  cluster_samples: 400
  resolution: 60     # grid of the value function on the projection plane
  basis: weights     # principal components of: weights (the map's, eq. 4.8) | data (the samples, end of 4.4)
  background: lift   # value behind 4.3-4.5: lift (V at the lifted plane point, 4.4) | spline (through the samples' V, 4.4)
  spline_smoothing: 1.0e-3  # > 0: smoothing of the thin-plate spline (background=spline)
  clusters: {rows: 2, cols: 2}      # figure 4.1: four nodes, four clusters in R^10
  state_value: {rows: 1, cols: 2}   # figures 4.2-4.3: two nodes in (theta, omega, V)
  state: {rows: 2, cols: 4}         # figure 4.4: eight nodes in (theta, omega)
  state_action: {rows: 3, cols: 4}  # figure 4.5: (theta, omega, u)
