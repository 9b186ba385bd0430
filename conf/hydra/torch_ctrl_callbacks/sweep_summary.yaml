# @package hydra.callbacks
# A sweep (python train.py -m ...) ends with <sweep dir>/sweep_summary.csv and the same table
# printed: one row per job, its overrides, the objective of its summary.json, its status
# (docs/cli.md, sweeps). A default of every run: conf/hydra/help/torch_ctrl.yaml's defaults list.
sweep_summary:
  _target_: torch_ctrl.experiments._sweep_summary.SweepSummary
