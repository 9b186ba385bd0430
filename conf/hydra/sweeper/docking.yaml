# Optuna search for task docking: minimize its objective, the RMS of e_p2p (docs/docking.md).
#   python train.py -m hydra/sweeper=docking <experiment=...> <key>='interval(lo,hi)' ...
defaults:
  - optuna

direction: minimize
study_name: docking
n_trials: 20
n_jobs: 1
