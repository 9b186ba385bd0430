"""Sweeps through ``python train.py -m``: Hydra's submitit launcher (local), the joblib launcher
and the optuna sweeper, each on a tiny budget; the SLURM preset's composition; the table a sweep
ends with (``sweep_summary.csv``)."""

from __future__ import annotations

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parents[1]
TINY = ["population=1", "trials=1", "env.trial_time=0.5", "logger=none",
        "learner.test_trial=false", "threads=1"]


def _multirun(tmp_path: Path, *overrides: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    out = subprocess.run([sys.executable, "train.py", "-m", *TINY, *overrides,
                          f"hydra.sweep.dir={tmp_path}"], capture_output=True, text=True,
                         cwd=ROOT, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return out


@pytest.mark.slow    # 15 s in CI; the joblib sweep of test_cli stays fast
def test_submitit_local_sweep_runs_two_jobs(tmp_path):
    _multirun(tmp_path, "hydra/launcher=submitit_local", "hydra.launcher.timeout_min=5",
              "seed=0,1")
    summaries = sorted(tmp_path.glob("*/summary.json"))
    assert len(summaries) == 2
    assert [json.loads(p.read_text())["trials_run"] for p in summaries] == [1, 1]
    logs = list((tmp_path / ".submitit").rglob("*_log.out"))
    assert len(logs) == 2                       # each job ran in its own submitit process


@pytest.mark.slow
def test_optuna_sweep_runs_three_trials_and_reports_the_best(tmp_path):
    _multirun(tmp_path, "hydra/sweeper=optuna", "hydra.sweeper.direction=maximize",
              "hydra.sweeper.n_trials=3", "hydra.sweeper.n_jobs=1",
              "hydra.sweeper.sampler.seed=0", "learner.eta_v=interval(10,100)")
    assert len(list(tmp_path.glob("*/summary.json"))) == 3
    best = (tmp_path / "optimization_results.yaml").read_text()
    assert "best_params" in best and "learner.eta_v" in best and "best_value" in best


def test_slurm_preset_sets_the_documented_keys():
    """The preset's defaults are those docs/ecosystem.md's table gives, and a key set on the
    command line reaches the launcher."""
    rows = re.findall(r"^  \| `([\w`, ]+)` \| ([^|]+?) \|",
                      (ROOT / "docs" / "ecosystem.md").read_text(), flags=re.M)
    documented = {key.strip("` "): value.split(" (")[0]
                  for keys, value in rows for key in keys.split(",")}
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        preset = compose("config", overrides=["hydra/launcher=slurm"],
                         return_hydra_config=True).hydra.launcher
        cli = compose("config", overrides=["hydra/launcher=slurm", "hydra.launcher.mem_gb=32"],
                      return_hydra_config=True).hydra.launcher
    assert preset._target_.endswith("submitit_launcher.SlurmLauncher")
    assert set(documented) == {"partition", "timeout_min", "cpus_per_task", "gpus_per_node",
                               "mem_gb", "array_parallelism", "account", "qos"}
    assert {key: str(preset[key]).replace("None", "null") for key in documented} == documented
    assert cli.mem_gb == 32 and cli.timeout_min == preset.timeout_min


WALK = ["experiment=random_walk_td0", "population=3", "trials=10", "logger=none"]


def _csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_a_joblib_sweep_ends_with_its_table(tmp_path):
    """Three jobs in two joblib worker processes: ``sweep_summary.csv`` in the sweep directory
    (a row per job: the swept key, the objective of the job's summary.json, the status, all its
    overrides) and the same table printed by the sweep's own process (issue 34); the jobs'
    lines labelled ``[job N]``, their train.log unlabelled."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    out = subprocess.run([sys.executable, "train.py", "-m", "hydra/launcher=joblib",
                          "hydra.launcher.n_jobs=2", *WALK, "learner.alpha=0.1,0.2,0.3",
                          f"hydra.sweep.dir={tmp_path}"], capture_output=True, text=True,
                         cwd=ROOT, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    rows = _csv(tmp_path / "sweep_summary.csv")
    assert list(rows[0]) == ["job", "learner.alpha", "objective", "status", "overrides", "dir"]
    assert [(r["job"], r["learner.alpha"], r["status"], r["dir"]) for r in rows] == [
        ("0", "0.1", "ok", "0"), ("1", "0.2", "ok", "1"), ("2", "0.3", "ok", "2")]
    for row in rows:
        summary = json.loads((tmp_path / row["dir"] / "summary.json").read_text())
        assert float(row["objective"]) == summary["objective"]
        assert row["overrides"] == " ".join([*WALK, f"learner.alpha={row['learner.alpha']}"])
    table = out.stdout.split(f"sweep summary: {tmp_path / 'sweep_summary.csv'}\n")[1]
    lines = table.splitlines()
    assert lines[0].split() == ["job", "learner.alpha", "objective", "status"]
    assert [line.split()[:2] for line in lines[1:4]] == [["0", "0.1"], ["1", "0.2"], ["2", "0.3"]]
    best = min(rows, key=lambda r: float(r["objective"]))        # an RMS error: minimized
    assert lines[4].startswith(f"best: job {best['job']} (objective ")
    assert lines[4].endswith(f"to minimize): {best['overrides']}")
    labelled = [line for line in out.stdout.splitlines() if "final RMS error" in line]
    assert sorted(line.split("]")[0] for line in labelled) == ["[job 0", "[job 1", "[job 2"]
    assert all("[job" not in (tmp_path / r["dir"] / "train.log").read_text() for r in rows)


def _job(root: Path, sub: str, num: int | None, overrides: list[str],
         summary: dict | None) -> None:
    """A job's run directory as Hydra and train.py leave it."""
    job = root / sub
    (job / ".hydra").mkdir(parents=True)
    (job / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump(overrides))
    if num is not None:
        (job / ".hydra" / "hydra.yaml").write_text(yaml.safe_dump({"hydra": {"job": {
            "num": num}}}))
    if summary is not None:
        (job / "summary.json").write_text(json.dumps(summary))


def test_the_table_tells_each_jobs_status_and_the_best(tmp_path, capsys):
    from omegaconf import OmegaConf

    from torch_ctrl.experiments._sweep_summary import SweepSummary
    fixed = ["population=2", "experiment=pendulum_thesis"]
    _job(tmp_path, "10", 10, [*fixed, "seed=10"], {"objective": 0.5,
                                                   "objective_direction": "maximize"})
    _job(tmp_path, "9", 9, [*fixed, "seed=9"], {"objective": 0.75, "status": "diverged",
                                                "objective_direction": "maximize"})
    _job(tmp_path, "a/b", None, [*fixed, "seed=1"], None)           # failed: no summary
    _job(tmp_path, "2", 2, [*fixed, "seed=2"], {"objective": 0.25,
                                                "objective_direction": "maximize"})
    cfg = OmegaConf.create({"hydra": {"sweep": {"dir": str(tmp_path)}}})
    SweepSummary().on_multirun_end(config=cfg)
    rows = _csv(tmp_path / "sweep_summary.csv")
    assert [(r["job"], r["seed"], r["objective"], r["status"], r["dir"]) for r in rows] == [
        ("2", "2", "0.25", "ok", "2"), ("9", "9", "0.75", "diverged", "9"),
        ("10", "10", "0.5", "ok", "10"), ("b", "1", "", "no summary", "a/b")]
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"sweep summary: {tmp_path / 'sweep_summary.csv'}"
    assert out[1].split() == ["job", "seed", "objective", "status"]
    assert out[-2].split() == ["b", "1", "-", "no", "summary"]
    # the diverged job's 0.75 is no result: the best is job 10's 0.5
    assert out[-1] == ("best: job 10 (objective 0.5, to maximize): population=2 "
                       "experiment=pendulum_thesis seed=10")


def test_tied_jobs_are_named_together_and_a_broken_sweep_dir_is_one_line(tmp_path, capsys):
    from omegaconf import OmegaConf

    from torch_ctrl.experiments._sweep_summary import SweepSummary, summarise
    for k in range(3):
        _job(tmp_path, str(k), k, [f"seed={k}"], {"objective": 1.0 if k else 0.0,
                                                 "objective_direction": "maximize"})
    assert summarise(tmp_path)[1].splitlines()[-1] == ("best: jobs 1, 2 tie (objective 1, to "
                                                       "maximize)")
    (tmp_path / "3" / ".hydra").mkdir(parents=True)
    (tmp_path / "3" / ".hydra" / "overrides.yaml").write_text("[unclosed")
    SweepSummary().on_multirun_end(config=OmegaConf.create({"hydra": {"sweep": {
        "dir": str(tmp_path)}}}))                                     # the sweep goes on
    err = capsys.readouterr().err
    assert err.startswith("sweep summary: not written (") and err.count("\n") == 1


def test_every_run_registers_the_sweep_summary_callback():
    from hydra.utils import get_class

    from torch_ctrl.experiments._sweep_summary import SweepSummary
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        for overrides in ([], ["hydra/launcher=joblib"], ["hydra/sweeper=pendulum"]):
            callbacks = compose("config", overrides=overrides,
                                return_hydra_config=True).hydra.callbacks
            assert get_class(callbacks.sweep_summary._target_) is SweepSummary
