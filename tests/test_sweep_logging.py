"""An optuna sweep's log, written to a pipe (not a terminal), has no plugin set-up chatter and no
colour codes: alembic's ``setup plugin`` lines are silenced by configuration, optuna's own lines
come through Hydra's log, plain (conf/hydra/torch_ctrl_optuna/plain.yaml, a default of every run
through conf/hydra/help/torch_ctrl.yaml); a basic sweep with it runs as before."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TINY = ["population=1", "trials=1", "env.trial_time=0.5", "logger=none",
        "learner.test_trial=false", "threads=1"]


@pytest.mark.parametrize("sweeper", [["hydra/sweeper=pendulum"], ["hydra/sweeper=optuna"]])
def test_an_optuna_sweep_logs_plain_text_without_plugin_chatter(tmp_path, sweeper):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    out = subprocess.run([sys.executable, "train.py", "-m", *TINY, *sweeper,
                          "hydra.sweeper.n_trials=1", "learner.eta_v=interval(10,100)",
                          f"hydra.sweep.dir={tmp_path}"], capture_output=True, text=True,
                         cwd=ROOT, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    log = out.stdout + out.stderr
    assert "\x1b[" not in log                                   # no ANSI colour codes
    assert "setup plugin" not in log                            # alembic's set-up lines
    assert "A new study created in memory" in log               # optuna's line, kept, plain
    assert (tmp_path / "0" / "summary.json").is_file()


def test_a_basic_sweep_with_the_plain_log_file_runs_as_before(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    out = subprocess.run([sys.executable, "train.py", "-m", *TINY, "seed=0,1",
                          f"hydra.sweep.dir={tmp_path}"],
                         capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "study" not in out.stdout + out.stderr              # optuna not set up
    assert len(list(tmp_path.glob("*/summary.json"))) == 2


@pytest.mark.parametrize("overrides", [[], ["hydra/sweeper=pendulum"],
                                       ["+hydra/torch_ctrl_optuna=plain"]])   # the old opt-in
def test_plain_optuna_logs_are_a_default_of_every_run(overrides):
    from hydra import compose, initialize_config_dir
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        hydra = compose("config", overrides=overrides, return_hydra_config=True).hydra
    assert "plain_optuna_log" in hydra.callbacks and "sweep_summary" in hydra.callbacks
    assert hydra.hydra_logging.loggers.alembic.level == "WARNING"
