"""Ctrl-C and SIGTERM: a run stops at the end of its current step and keeps what it computed.

``handled()`` (``train.py``, around a whole command) turns SIGINT and SIGTERM into an exit at
once: one line on stderr saying what is kept, and the exit code ``128 + signal`` (130, 143), no
traceback. Inside ``stopping(trainer)`` (a task, around ``trainer.run()``) the first signal asks
the trainer to stop after its current step (``request_stop``); the task then writes its
checkpoint, its summary (``status: interrupted``) and its figures, and ``train.py`` prints the
resume command. A second signal exits at once; checkpoints are written atomically
(``torch_ctrl.io``), so the last complete one is kept.

``handled(wait=True)`` is the parent of a sweep whose jobs run in worker processes (the joblib
launcher): the workers get the signal too (one process group) and stop and save as above, so
the parent notes the first signal, keeps waiting for them and exits ``128 + signal`` once the
sweep has returned; a second signal exits at once. A job of that sweep that has already begun
when the first signal is noted in its own process stops before its first step.

Handlers are installed from the main thread only (Python's rule), and never where the signal
was ignored (``SIG_IGN``: a run started with ``&`` from a non-interactive shell keeps ignoring
SIGINT); elsewhere both are no-ops.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)


@dataclass
class Stop:
    """What a ``stopping`` section received: the first signal's name (``"SIGINT"``), or ``None``."""

    signal: str | None = None


_target: tuple[Any, Stop] | None = None     # the trainer a first signal stops, and its record
_checkpoint: Path | None = None             # the run's checkpoint file (``checkpoint_at``)
_waiting: bool = False                      # ``handled(wait=True)``: a sweep's parent
_noted: str | None = None                   # the first signal a waiting parent received
_handled: bool = False                      # inside ``handled()`` in this process


def exit_code(name: str) -> int:
    """The shell's exit code of a run ended by signal ``name``: ``128 + signum``."""
    return 128 + signal.Signals[name].value


def in_handled_process() -> bool:
    """Whether this process runs inside ``handled()`` (``train.py``'s own process; a sweep's
    worker process does not)."""
    return _handled


def _say(text: str) -> None:
    """One line on stderr from the handler; dropped where the signal came while stderr was
    being written (a buffered stream refuses a reentrant write)."""
    try:
        print(text, file=sys.stderr, flush=True)
    except RuntimeError:
        pass


def _kept() -> str:
    """What an exit at once leaves: the run's last complete checkpoint, or nothing (a sweep's
    parent: each job's)."""
    if _waiting:
        return "each job keeps its last complete checkpoint, where it wrote one"
    if _checkpoint is not None and _checkpoint.is_file():
        return f"the last complete checkpoint {_checkpoint} is kept"
    return "nothing saved"


def _stop_trainer(name: str) -> None:
    """First signal inside ``stopping``: ask the trainer to stop after its step."""
    trainer, stop = _target
    stop.signal = name
    trainer.request_stop(f"interrupted by {name}")
    _say(f"{name}: stopping after this step, then saving the checkpoint, summary and "
         f"figures ({name} again exits at once)")


def _note(name: str) -> None:
    """First signal in a waiting sweep parent: keep waiting for the jobs, which stop and save."""
    global _noted
    _noted = name
    _say(f"{name}: the sweep's jobs stop after their step and save; waiting for them ({name} "
         f"again exits at once)")


def _handler(signum: int, frame: object) -> None:
    """A first signal stops the trainer (inside ``stopping``) or is noted (a waiting sweep
    parent); otherwise, and on a second signal, exit at once without a traceback."""
    name = signal.Signals(signum).name
    first = _noted is None
    if first and _target is not None and _target[1].signal is None:
        _stop_trainer(name)
        return
    if first and _waiting and _target is None:
        _note(name)
        return
    _say(f"{name}: exiting now ({_kept()})")
    raise SystemExit(128 + signum)


@contextlib.contextmanager
def _installed() -> Iterator[None]:
    """``_handler`` for SIGINT and SIGTERM inside the block (not for an ignored one), the
    previous handlers after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in SIGNALS
                if signal.getsignal(s) is not signal.SIG_IGN}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@contextlib.contextmanager
def handled(wait: bool = False) -> Iterator[None]:
    """SIGINT and SIGTERM exit at once (one line, exit 130 / 143) inside the block, except in a
    ``stopping`` section; with ``wait`` (a sweep whose jobs run in worker processes), a first
    signal is noted and the block exits ``128 + signal`` when it ends."""
    global _waiting, _noted, _handled
    _waiting, _noted, _handled = wait, None, True
    try:
        with _installed():
            yield
    finally:
        noted, _waiting, _noted, _handled = _noted, False, None, False   # nothing outlives it
    if noted is not None:
        raise SystemExit(exit_code(noted))


@contextlib.contextmanager
def checkpoint_at(path: Path) -> Iterator[None]:
    """Inside the block, an exit at once says whether the run's checkpoint ``path`` is kept."""
    global _checkpoint
    outer, _checkpoint = _checkpoint, Path(path)
    try:
        yield
    finally:
        _checkpoint = outer


@contextlib.contextmanager
def stopping(trainer: Any) -> Iterator[Stop]:
    """The first SIGINT or SIGTERM inside the block stops ``trainer`` after its current step
    (``trainer.request_stop``); the yielded ``Stop`` says which signal came (one already noted
    by a waiting sweep parent stops it before its first step)."""
    global _target
    stop, outer = Stop(signal=_noted), _target
    if _noted is not None:
        trainer.request_stop(f"interrupted by {_noted}")
    with _installed():
        _target = (trainer, stop)
        try:
            yield stop
        finally:
            _target = outer
