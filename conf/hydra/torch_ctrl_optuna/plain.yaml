# @package hydra
# Optuna sweeps' logs plain where they are not a terminal (torch_ctrl/experiments/_sweep_logging.py):
# no "setup plugin alembic..." lines (alembic, imported by optuna, logs them at INFO), optuna's own
# lines through Hydra's log without colour codes. +hydra/torch_ctrl_optuna=plain (nothing changes
# where optuna is not the sweeper).
hydra_logging:
  loggers:
    alembic:
      level: WARNING
callbacks:
  plain_optuna_log:
    _target_: torch_ctrl.experiments._sweep_logging.PlainOptunaLog
