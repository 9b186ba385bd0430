# Optuna search for task som_figures: minimize figure 4.1's quantization error (docs/cli.md).
#   python train.py -m hydra/sweeper=som_figures <experiment=...> <key>='interval(lo,hi)' ...
defaults:
  - optuna

direction: minimize
study_name: som_figures
n_trials: 20
n_jobs: 1
