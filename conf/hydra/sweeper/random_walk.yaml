# Optuna search for task random_walk: minimize its objective, the final RMS error (docs/cli.md).
#   python train.py -m hydra/sweeper=random_walk <experiment=...> <key>='interval(lo,hi)' ...
defaults:
  - optuna

direction: minimize
study_name: random_walk
n_trials: 20
n_jobs: 1
