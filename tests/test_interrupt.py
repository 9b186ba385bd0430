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

import train

from tests.conftest import CONF, make_cfg
from torch_ctrl import interrupt
from torch_ctrl.io import load_checkpoint

ROOT = Path(CONF).parent
PENDULUM = ["population=1", "trials=6", "env.trial_time=1.0", "logger.tensorboard=false",
            "trainer.compile=false"]
DOCKING = ["experiment=docking_pd", "population=1", "env.duration=1200", "env.success_time=40",
           "logger.tensorboard=false", "logger.checkpoint_every=1", "trainer.compile=false"]
# per task: the overrides, and a progress line that shows the run is under way, not near its end
CASES = {"pendulum": (PENDULUM, "trial    1/6"), "docking": (DOCKING, "t=     120 s")}
WALL_CLOCK = {"wall_s", "learner_steps_per_s", "steps_per_second"}


@pytest.fixture(autouse=True)
def terminal_signals():
    """The signal dispositions of a process started from a terminal, for this test: a
    pytest-xdist worker ignores SIGINT (its controller takes Ctrl-C), and an ignored signal is
    left alone by ``interrupt`` (``test_an_ignored_signal_stays_ignored``)."""
    previous = {signal.SIGINT: signal.signal(signal.SIGINT, signal.default_int_handler),
                signal.SIGTERM: signal.signal(signal.SIGTERM, signal.SIG_DFL)}
    yield
    for sig, handler in previous.items():
        signal.signal(sig, handler)


def _as_from_a_terminal() -> None:
    """In the child before ``exec``: SIGINT and SIGTERM at their defaults (see above)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)


def start(args: list[str], run_dir: Path) -> subprocess.Popen:
    """``python train.py *args`` into ``run_dir``, its output in pipes, as if started from a
    terminal."""
    return subprocess.Popen([sys.executable, "train.py", *args, f"hydra.run.dir={run_dir}"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg"},
                            preexec_fn=_as_from_a_terminal)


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


# the pendulum's SIGINT case runs in CI (a few seconds); the other three are slow
SIGNAL_CASES = [pytest.param(case, sig, id=f"{case}-{sig.name}",
                             marks=() if (case, sig) == ("pendulum", signal.SIGINT)
                             else pytest.mark.slow)
                for case in sorted(CASES) for sig in (signal.SIGINT, signal.SIGTERM)]


@pytest.mark.parametrize("case, sig", SIGNAL_CASES)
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
        assert 1 <= summary["trials_run"] < 6 and len(summary["t_up"]) == 1
    else:
        assert 120 <= summary["simulated_s"] < 1200 and summary["trials"] >= 1
    line = next(x for x in err.splitlines() if x.startswith(f"interrupted by {sig.name}"))
    command = shlex.split(line.split("resume with: ", 1)[1])
    assert command[:2] == ["python", "train.py"] and command[-1] == f"resume={run}/checkpoint.pt"

    quick = "logger.figures=false"                          # resumable: the same run, sooner
    full = train.train(make_cfg(*args, quick), tmp_path / "full")
    resumed = train.train(make_cfg(*command[2:], quick), tmp_path / "resumed")
    assert resumed["status"] == "ok"
    assert comparable(resumed) == comparable(full)
    ends = [load_checkpoint(tmp_path / d / "checkpoint.pt")["state"]["trainer"]
            for d in ("full", "resumed")]
    for name, h in ends[0]["history"].items():
        assert torch.equal(ends[1]["history"][name].nan_to_num(-1), h.nan_to_num(-1)), name


@pytest.mark.slow
def test_a_second_signal_exits_at_once_without_a_traceback(tmp_path):
    run = tmp_path / "run"
    proc = start([*PENDULUM, "trials=200", "logger.checkpoint_every=1"], run)
    wait_for_line(proc, run / "train.log", "trial    2/200")   # trial 1's checkpoint is written
    proc.send_signal(signal.SIGINT)
    wait_for_line(proc, run / "train.log", "SIGINT: stopping after this step")  # the first seen
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert f"SIGINT: exiting now (the last complete checkpoint {run / 'checkpoint.pt'} is kept)" in err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
    state = load_checkpoint(run / "checkpoint.pt")["state"]["trainer"]   # complete (atomic)
    assert state["global_step"] > 0                         # one written during training
    assert not list(run.glob(".checkpoint.pt.*.tmp"))       # no half-written one left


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


def test_a_signal_outside_stopping_exits_at_once_saying_what_is_kept(capsys, tmp_path):
    with pytest.raises(SystemExit) as exc, interrupt.handled():
        os.kill(os.getpid(), signal.SIGINT)
    assert exc.value.code == 130
    assert "SIGINT: exiting now (nothing saved)" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler   # put back
    checkpoint = tmp_path / "checkpoint.pt"
    checkpoint.write_bytes(b"")
    with pytest.raises(SystemExit), interrupt.handled(), interrupt.checkpoint_at(checkpoint):
        os.kill(os.getpid(), signal.SIGTERM)
    assert (f"SIGTERM: exiting now (the last complete checkpoint {checkpoint} is kept)"
            in capsys.readouterr().err)


def test_an_ignored_signal_stays_ignored():
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)   # a run started with & by a script
    try:
        with interrupt.handled(), interrupt.stopping(_Trainer()) as stop:
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGINT)
        assert stop.signal is None
    finally:
        signal.signal(signal.SIGINT, previous)


def test_a_sweeps_parent_waits_for_its_jobs_then_exits_128_plus_the_signal(capsys):
    trainer = _Trainer()
    with pytest.raises(SystemExit) as exc, interrupt.handled(wait=True):
        os.kill(os.getpid(), signal.SIGINT)                  # noted: the block goes on
        assert "waiting for them (SIGINT again exits at once)" in capsys.readouterr().err
        with interrupt.stopping(trainer) as stop:            # a job begun after it: stopped
            assert trainer.reason == "interrupted by SIGINT" and stop.signal == "SIGINT"
    assert exc.value.code == 130
    with pytest.raises(SystemExit) as exc, interrupt.handled(wait=True):
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGTERM)                 # a second signal: at once
        raise AssertionError("not reached")
    assert exc.value.code == 143 and "SIGTERM: exiting now" in capsys.readouterr().err
    later = _Trainer()                       # a run after the sweep, in the same process
    with interrupt.stopping(later) as stop:
        pass
    assert later.reason is None and stop.signal is None     # the noted signal did not outlive it


def test_an_interrupted_job_of_a_worker_process_returns_its_result(monkeypatch, tmp_path):
    """A joblib worker (no ``interrupt.handled`` in its process) returns the interrupted job's
    result to the sweep's parent; a single run exits 130."""
    summary = {"status": "interrupted", "interrupted_by": "SIGINT", "objective": 0.5}
    monkeypatch.setattr(train, "train", lambda cfg, run_dir: summary)
    hydra = ["hydra/job_logging=disabled", "hydra/hydra_logging=disabled"]
    monkeypatch.setattr(sys, "argv", ["train.py", "-m", "seed=0", *hydra,
                                      f"hydra.sweep.dir={tmp_path / 'sweep'}"])
    train.main()                                      # returns: no SystemExit
    monkeypatch.setattr(sys, "argv", ["train.py", *hydra, f"hydra.run.dir={tmp_path / 'run'}"])
    with pytest.raises(SystemExit) as exc:
        train.main()
    assert exc.value.code == 130
