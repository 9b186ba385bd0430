"""TensorBoard names a sweep job's run by its overrides (issue 34): ``<job dir>/tb/<overrides>``
(``torch_ctrl.logging.sweep_run_name``); a single run's events stay in ``<run dir>/tb``."""

import subprocess
import sys
from pathlib import Path

import yaml

from torch_ctrl.logging import NAME_CHARS, RunLogger, sweep_run_name

ROOT = Path(__file__).resolve().parents[1]


def test_a_sweeps_jobs_have_tensorboard_runs_named_by_their_overrides(tmp_path):
    out = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), "-m", "population=1", "trials=1",
         "env.trial_time=0.2", "logger.figures=false", "trainer.compile=false",
         "learner.eta_v=10,20", f"hydra.sweep.dir={tmp_path}"],
        capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    for job, eta in ((0, 10), (1, 20)):
        runs = [p.name for p in (tmp_path / str(job) / "tb").iterdir() if p.is_dir()]
        # the job's overrides as Hydra records them (a sweep job's booleans read False)
        recorded = yaml.safe_load((tmp_path / str(job) / ".hydra" / "overrides.yaml").read_text())
        assert runs == [",".join(sorted(recorded))] and f"learner.eta_v={eta}" in runs[0]
        assert runs[0].startswith("env.trial_time=0.2,learner.eta_v=")
        assert any((tmp_path / str(job) / "tb" / runs[0]).glob("events.out.tfevents.*"))


def test_outside_a_sweep_the_events_stay_in_tb(tmp_path):
    assert sweep_run_name() is None
    logger = RunLogger(tmp_path)
    assert logger.events_dir == tmp_path / "tb"
    named = RunLogger(tmp_path / "b", run_name="x=1")
    assert named.events_dir == tmp_path / "b" / "tb" / "x=1"
    logger.close()
    named.close()
    assert NAME_CHARS < 255
