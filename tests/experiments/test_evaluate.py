"""``task=evaluate``: a checkpoint of a train.py run, rebuilt from its .hydra/config.yaml,
reproduces the run's own test trial exactly and writes the summary, figures and GIF."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf
from PIL import Image

from tests.conftest import make_cfg
from train import main, train
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments.evaluate import docking_gif

ROOT = Path(__file__).resolve().parents[2]
# the default run (thesis preset, trials from the bottom), shortened to 4 trials of 10 s: enough
# for a test trial that comes up (t_up 0.80 and 0.94 s; 0.26 and 0 after 3 trials), so that t_up
# depends on the trained weights
RUN = ["population=2", "trials=4", "env.trial_time=10.0", "dtype=float64", "trainer.compile=false",
       "logger.tensorboard=false",
       "logger.figures=false", "logger.progress_every=0"]


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory) -> Path:
    """A small default run written by ``python train.py`` (so it has Hydra's ``.hydra/``), run
    in-process (Hydra parses ``sys.argv``, as tests/test_cli.py): no second interpreter to
    start, the run the same."""
    run_dir = tmp_path_factory.mktemp("run")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sys, "argv", ["train.py", *RUN, f"hydra.run.dir={run_dir}",
                                 "hydra/job_logging=disabled", "hydra/hydra_logging=disabled"])
        main()                                          # returns: no SystemExit
    assert (run_dir / ".hydra" / "config.yaml").is_file()
    return run_dir


def test_evaluate_reproduces_the_runs_test_trial_exactly(trained_run, tmp_path):
    summary = train(make_cfg("experiment=evaluate", "evaluate.gif_fps=2",
                             f"evaluate.checkpoint={trained_run / 'checkpoint.pt'}"), tmp_path)
    run = json.loads((trained_run / "summary.json").read_text())
    assert min(run["test_t_up"]) > 0.5                          # the trained weights matter
    (trial,) = summary["trials"]
    assert trial["t_up"] == run["test_t_up"]                    # float64: exactly equal
    assert trial["start_state"] == [[math.pi, 0.0]] * 2
    assert summary["trials_trained"] == 4
    assert json.loads((tmp_path / "summary.json").read_text())["trials"][0]["t_up"] == \
        run["test_t_up"]
    for name in ("value_function", "test_trial", "test_action"):
        assert (tmp_path / "figures" / f"{name}.png").stat().st_size > 1000
    gif = Image.open(tmp_path / "replay.gif")
    assert gif.n_frames == 20                                   # 10 s at 2 frames per second


@pytest.mark.slow
def test_evaluate_random_and_listed_starts(trained_run, tmp_path):
    ck = f"evaluate.checkpoint={trained_run / 'checkpoint.pt'}"
    rand = train(make_cfg("experiment=evaluate", ck, "evaluate.start=random",
                          "evaluate.seeds=[3]", "evaluate.trials=2", "evaluate.gif=false"),
                 tmp_path / "random")
    assert [(t["seed"], t["trial"]) for t in rand["trials"]] == [(3, 0), (3, 1)]
    starts = [t["start_state"][i][0] for t in rand["trials"] for i in range(2)]
    assert len(set(starts)) == 4 and all(-math.pi <= s < math.pi for s in starts)
    listed = train(make_cfg("experiment=evaluate", ck, "evaluate.start=[[1.0,-2.0]]",
                            "evaluate.gif=false"), tmp_path / "listed")
    assert listed["trials"][0]["start_state"] == [[1.0, -2.0]] * 2


def test_evaluate_bad_input_names_the_key(tmp_path):
    with pytest.raises(ConfigError, match="evaluate.checkpoint"):
        train(make_cfg("experiment=evaluate", f"evaluate.checkpoint={tmp_path}/none.pt"),
              tmp_path)
    (tmp_path / "checkpoint.pt").write_bytes(b"x")
    with pytest.raises(ConfigError, match=r"\.hydra/config\.yaml"):
        train(make_cfg("experiment=evaluate", f"evaluate.checkpoint={tmp_path}/checkpoint.pt"),
              tmp_path)


def test_docking_gif_draws_errors_and_forces(tmp_path):
    t = np.arange(0.0, 200.0, 1.0)
    e = 0.05 * np.stack([np.sin(t / 30), np.cos(t / 40)], 1)
    f = 100 * np.stack([np.cos(t / 30), -np.sin(t / 40)], 1)
    docking_gif(t, e, f, 0.3, 150.0, tmp_path / "docking.gif", seconds_per_frame=20.0)
    assert Image.open(tmp_path / "docking.gif").n_frames == 10


@pytest.mark.slow
def test_evaluate_a_docking_checkpoint_runs_greedy_and_writes_the_replay(tmp_path):
    """A docking_ctrl checkpoint: its trained value flies fresh simulations greedily."""
    run_dir = tmp_path / "run"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    args = ["experiment=docking_ctrl", "population=1", "env.controller_dt=1.0",
            "learner.integrator=exact", "policy.exploration.discretisation=unit",
            "env.duration=800", "init.grid_points=9",
            "logger.tensorboard=false", "logger.figures=false", "logger.progress_every=0"]
    out = subprocess.run([sys.executable, "train.py", *args, f"hydra.run.dir={run_dir}"],
                         capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    cfg = make_cfg("experiment=evaluate", f"evaluate.checkpoint={run_dir / 'checkpoint.pt'}",
                   "evaluate.seeds=[3,4]", "evaluate.trials=1")
    summary = train(cfg, tmp_path / "eval")
    assert summary["of"] == "docking" and [t["seed"] for t in summary["trials"]] == [3, 4]
    assert all(0 <= t["windows_inside_bounds"] <= 1 for t in summary["trials"])
    assert summary["trials"][0]["last_400s"] != summary["trials"][1]["last_400s"]   # two seeds
    assert Image.open(tmp_path / "eval" / "replay.gif").n_frames > 10


def _in_process_run(run_dir: Path, *overrides: str) -> dict:
    """``train`` of ``overrides`` into ``run_dir``, with the ``.hydra/config.yaml`` that
    ``python train.py`` writes beside the checkpoint."""
    summary = train(make_cfg(*overrides), run_dir)
    (run_dir / ".hydra").mkdir()
    OmegaConf.save(make_cfg(*overrides), run_dir / ".hydra" / "config.yaml")
    return summary


def test_a_docking_evaluation_reports_the_training_runs_own_metrics(tmp_path, capsys):
    """A PD run learns nothing: evaluated on its own seed for its own duration, the test run is
    the training run, so every metric of the evaluation is the run's own."""
    run = tmp_path / "run"
    trained = _in_process_run(run, "experiment=docking_pd", "population=1", "env.duration=80",
                              "env.success_time=40", "logger.tensorboard=false",
                              "logger.figures=false", "logger.progress_every=0")
    ev = train(make_cfg("experiment=evaluate", f"evaluate.checkpoint={run / 'checkpoint.pt'}",
                        "evaluate.seeds=[0]", "evaluate.trials=2", "evaluate.gif=false"),
               tmp_path / "eval")
    assert ev["rms_e_p2p"] == trained["last_400s"]["rms_e_p2p"] == ev["objective"]
    assert ev["fuel_per_400s"] == trained["last_400s"]["fuel_per_400s"]
    assert ev["windows_inside_bounds"] == trained["windows_inside_bounds"] == ev["success_rate"]
    assert ev["failures_per_simulation"] == trained["failures_per_simulation"]
    assert ev["objective_direction"] == "minimize"
    assert {p.stem for p in (tmp_path / "eval" / "figures").glob("*.png")} == {
        "errors", "rates", "forces"}
    line = capsys.readouterr().out.splitlines()[-1]
    assert f"RMS e_p2p {1e3 * trained['last_400s']['rms_e_p2p']:.2f} mm" in line
    assert f"fuel {trained['last_400s']['fuel_per_400s']:.0f} N s" in line
    assert "failures per simulation 0.00" in line


def test_a_pendulum_evaluation_prints_t_up_per_start(trained_run, tmp_path, capsys):
    ev = train(make_cfg("experiment=evaluate",
                        f"evaluate.checkpoint={trained_run / 'checkpoint.pt'}",
                        "evaluate.gif=false"), tmp_path)
    assert ev["objective"] == ev["success_rate"] and ev["objective_direction"] == "maximize"
    line = capsys.readouterr().out.splitlines()[-1]
    t_up = ", ".join(f"{v:.2f}" for v in ev["trials"][0]["t_up"])
    assert f"t_up [s] per learner, per start: fixed: {t_up}" in line


def test_evaluate_a_damaged_checkpoint_is_bad_input_in_one_line(tmp_path, monkeypatch, capsys):
    """In-process (a ``ConfigError``) and on the command line (exit 2, one line)."""
    checkpoint = tmp_path / "checkpoint.pt"
    (tmp_path / ".hydra").mkdir()
    OmegaConf.save(make_cfg(*RUN), tmp_path / ".hydra" / "config.yaml")
    checkpoint.write_bytes(b"not a checkpoint")
    with pytest.raises(ConfigError, match="evaluate.checkpoint=.*damaged") as exc:
        train(make_cfg("experiment=evaluate", f"evaluate.checkpoint={checkpoint}"),
              tmp_path / "eval")
    assert "\n" not in str(exc.value)
    code, err = cli(monkeypatch, capsys, "experiment=evaluate", f"evaluate.checkpoint={checkpoint}",
                    f"hydra.run.dir={tmp_path / 'cli'}")
    assert code == 2 and err.startswith("config error: evaluate.checkpoint=")
    assert len(err.strip().splitlines()) == 1 and "damaged" in err


def cli(monkeypatch, capsys, *args: str) -> tuple[int, str]:
    """``python train.py *args`` in-process (as tests/test_cli.py): (exit code, stderr)."""
    monkeypatch.setattr(sys, "argv", ["train.py", *args, "hydra/job_logging=disabled",
                                      "hydra/hydra_logging=disabled"])
    try:
        main()
    except SystemExit as exc:
        return exc.code, capsys.readouterr().err
    return 0, capsys.readouterr().err
