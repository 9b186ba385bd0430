# Optuna search for task ct (the pendulum, the cart-pole, any plant): maximize its objective, the success rate (docs/cli.md).
#   python train.py -m hydra/sweeper=pendulum <experiment=...> <key>='interval(lo,hi)' ...
defaults:
  - optuna

direction: maximize
study_name: pendulum
n_trials: 20
n_jobs: 1
