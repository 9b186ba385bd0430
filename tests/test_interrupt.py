"""Ctrl-C and SIGTERM keep a run (issue 23): a signal sent to ``python train.py`` mid-run ends it
with exit 130 / 143 after it wrote its checkpoint, a summary with ``status: interrupted`` and its
figures, and printed the resume command; resumed, it ends as the uninterrupted run. A second
signal exits at once, without a traceback. ``torch_ctrl.interrupt`` in-process: a first signal
inside ``stopping`` stops the trainer after its step."""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from tests.conftest import CONF, make_cfg
from torch_ctrl import interrupt
from torch_ctrl.io import load_checkpoint
from train import train

ROOT = Path(CONF).parent
PENDULUM = ["population=2", "trials=6", "env.trial_time=2.0", "logger.tensorboard=false",
            "trainer.compile=false"]
DOCKING = ["experiment=docking_pd", "population=1", "env.duration=1200", "env.success_time=40",
           "logger.tensorboard=false", "logger.checkpoint_every=1", "trainer.compile=false"]
# per task: the overrides, and a progress line that shows the run is under way, not near its end
CASES = {"pendulum": (PENDULUM, "trial    2/6"), "docking": (DOCKING, "t=     120 s")}
WALL_CLOCK = {"wall_s", "learner_steps_per_s", "steps_per_second"}


def start(args: list[str], run_dir: Path) -> subprocess.Popen:
    """``python train.py *args`` into ``run_dir``, its output in pipes."""
    return subprocess.Popen([sys.executable, "train.py", *args, f"hydra.run.dir={run_dir}"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg"})


def wait_for_line(proc: subprocess.Popen, log: Path, text: str, timeout: float = 90) -> None:
    """Poll ``log`` until it holds ``text`` (the run is under way)."""
    deadline = time.time() + timeout
    while time.time() < deadline and proc.poll() is None:
        if log.is_file() and text in log.read_text():
            return
        time.sleep(0.02)
    proc.kill()
    raise AssertionError(f"no {text!r} in {log} (exit {proc.poll()}): {proc.communicate()}")


def comparable(summary: dict) -> dict:
    """A summary without its wall-clock numbers and what says how it ended."""
    return {k: v for k, v in summary.items()
            if k not in WALL_CLOCK | {"status", "interrupted_by"}}


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("case", sorted(CASES))
def test_a_signal_keeps_the_run_and_its_resume_equals_the_uninterrupted_run(tmp_path, case,
                                                                            sig):
    args, under_way = CASES[case]
    run = tmp_path / "interrupted"
    proc = start(args, run)
    wait_for_line(proc, run / "train.log", under_way)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 128 + sig, err
    assert "Traceback" not in err
    summary = json.loads((run / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["interrupted_by"] == sig.name
    assert list((run / "figures").glob("*.png"))
    state = load_checkpoint(run / "checkpoint.pt")["state"]["trainer"]
    assert state["global_step"] > 0
    if case == "pendulum":
        assert 2 <= summary["trials_run"] < 6 and len(summary["t_up"]) == 2
    else:
        assert 120 <= summary["simulated_s"] < 1200 and summary["trials"] >= 1
    line = next(x for x in err.splitlines() if x.startswith(f"interrupted by {sig.name}"))
    command = shlex.split(line.split("resume with: ", 1)[1])
    assert command[:2] == ["python", "train.py"] and command[-1] == f"resume={run}/checkpoint.pt"

    full = train(make_cfg(*args), tmp_path / "full")
    resumed = train(make_cfg(*command[2:]), tmp_path / "resumed")
    assert resumed["status"] == "ok"
    assert comparable(resumed) == comparable(full)
    ends = [load_checkpoint(tmp_path / d / "checkpoint.pt")["state"]["trainer"]
            for d in ("full", "resumed")]
    for name, h in ends[0]["history"].items():
        assert torch.equal(ends[1]["history"][name].nan_to_num(-1), h.nan_to_num(-1)), name


@pytest.mark.slow
def test_a_second_signal_exits_at_once_without_a_traceback(tmp_path):
    run = tmp_path / "run"
    proc = start([*PENDULUM, "trials=200"], run)
    wait_for_line(proc, run / "train.log", "trial    1/200")
    proc.send_signal(signal.SIGINT)
    wait_for_line(proc, run / "train.log", "SIGINT: stopping after this step")  # the first seen
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "SIGINT: exiting now" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    load_checkpoint(run / "checkpoint.pt")                  # complete (written atomically)


class _Trainer:
    """What ``stopping`` needs of a trainer."""

    def __init__(self) -> None:
        self.reason: str | None = None

    def request_stop(self, reason: str) -> None:
        self.reason = reason


def test_a_first_signal_inside_stopping_asks_the_trainer_to_stop(capsys):
    trainer = _Trainer()
    with interrupt.stopping(trainer) as stop:
        os.kill(os.getpid(), signal.SIGTERM)
    assert stop.signal == "SIGTERM" and trainer.reason == "interrupted by SIGTERM"
    assert "SIGTERM again exits at once" in capsys.readouterr().err
    assert interrupt.exit_code("SIGTERM") == 143 and interrupt.exit_code("SIGINT") == 130


def test_a_signal_outside_stopping_exits_at_once(capsys):
    with pytest.raises(SystemExit) as exc, interrupt.handled():
        os.kill(os.getpid(), signal.SIGINT)
    assert exc.value.code == 130
    assert "SIGINT: exiting now" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler   # put back
