"""Ctrl-C and SIGTERM: a run stops at the end of its current step and keeps what it computed.

``handled()`` (``train.py``, around a whole command) turns SIGINT and SIGTERM into an exit at
once: one line on stderr and the exit code ``128 + signal`` (130, 143), no traceback. Inside
``stopping(trainer)`` (a task, around ``trainer.run()``) the first signal asks the trainer to stop
after its current step (``request_stop``); the task then writes its checkpoint, its summary
(``status: interrupted``) and its figures, and ``train.py`` prints the resume command. A second
signal exits at once; checkpoints are written atomically (``torch_ctrl.io``), so the last complete
one is kept.

Handlers are installed from the main thread only (Python's rule); elsewhere both are no-ops.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)


@dataclass
class Stop:
    """What a ``stopping`` section received: the first signal's name (``"SIGINT"``), or ``None``."""

    signal: str | None = None


_target: tuple[Any, Stop] | None = None     # the trainer a first signal stops, and its record


def exit_code(name: str) -> int:
    """The shell's exit code of a run ended by signal ``name``: ``128 + signum``."""
    return 128 + signal.Signals[name].value


def _say(text: str) -> None:
    """One line on stderr from the handler; dropped where the signal came while stderr was
    being written (a buffered stream refuses a reentrant write)."""
    try:
        print(text, file=sys.stderr, flush=True)
    except RuntimeError:
        pass


def _handler(signum: int, frame: object) -> None:
    """First signal inside ``stopping``: ask the trainer to stop after its step. Otherwise
    (outside, or a second signal): exit at once, without a traceback."""
    name = signal.Signals(signum).name
    if _target is not None and _target[1].signal is None:
        trainer, stop = _target
        stop.signal = name
        trainer.request_stop(f"interrupted by {name}")
        _say(f"{name}: stopping after this step, then saving the checkpoint, summary and "
             f"figures ({name} again exits at once)")
        return
    _say(f"{name}: exiting now (the last complete checkpoint is kept)")
    raise SystemExit(128 + signum)


@contextlib.contextmanager
def _installed() -> Iterator[None]:
    """``_handler`` for SIGINT and SIGTERM inside the block, the previous handlers after it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _handler) for s in SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """SIGINT and SIGTERM exit at once (one line, exit 130 / 143) inside the block, except in a
    ``stopping`` section."""
    with _installed():
        yield


@contextlib.contextmanager
def stopping(trainer: Any) -> Iterator[Stop]:
    """The first SIGINT or SIGTERM inside the block stops ``trainer`` after its current step
    (``trainer.request_stop``); the yielded ``Stop`` says which signal came."""
    global _target
    stop, outer = Stop(), _target
    with _installed():
        _target = (trainer, stop)
        try:
            yield stop
        finally:
            _target = outer
