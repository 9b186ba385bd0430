"""Optuna sweeps' logs without plugin chatter or colour codes where they are not a terminal.

Two sources, both at the sweep's start in the process ``python train.py -m`` started:

- alembic (which optuna imports) logs ``setup plugin alembic...`` at INFO, seven lines through
  Hydra's own log: ``conf/hydra/torch_ctrl_optuna/plain.yaml`` sets the ``alembic`` logger to
  WARNING in ``hydra.hydra_logging`` (configuration only);
- optuna logs through a handler of its own with colorlog's colour codes (``A new study created
  in memory ...``), made at its import, after Hydra's logging is configured, and setting its
  own level, so no logging configuration reaches it. ``PlainOptunaLog`` (a Hydra callback,
  registered by the same file) sends optuna's records through Hydra's log instead, plain,
  where ``sys.stderr`` is not a terminal (a file, a pipe, a CI log); on a terminal optuna keeps
  its colours.

The file is selected with ``+hydra/torch_ctrl_optuna=plain``; as a default of every run (a
defaults entry beside the sweep summary's) it changes nothing where optuna is not the sweeper.
"""

from __future__ import annotations

import sys
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf


class PlainOptunaLog(Callback):
    """``on_multirun_start`` of an optuna sweep: optuna's records through Hydra's log
    (propagated to the root logger, optuna's colour handler removed) where ``sys.stderr`` is not
    a terminal."""

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        sweeper = str(OmegaConf.select(config, "hydra.sweeper._target_", default=""))
        if "optuna" not in sweeper or sys.stderr.isatty():
            return
        import optuna

        optuna.logging.disable_default_handler()
        optuna.logging.enable_propagation()
