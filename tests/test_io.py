"""Files written atomically (``torch_ctrl.io``) are readable as the umask allows (issue 34):
``tempfile.mkstemp`` made them 0600 under any umask, so teammates and a shared TensorBoard could
not read a run's ``checkpoint.pt`` or ``summary.json``."""

from __future__ import annotations

import contextlib
import os
import stat
from collections.abc import Iterator
from pathlib import Path

import pytest
import torch

from tests.conftest import make_cfg
from torch_ctrl.io import load_checkpoint, save_checkpoint, write_json
from train import train


@contextlib.contextmanager
def umask(mask: int) -> Iterator[None]:
    """The process's umask set to ``mask`` inside the block."""
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_atomic_files_follow_the_umask(tmp_path, mask, expected):
    with umask(mask):
        write_json(tmp_path / "summary.json", {"objective": 1.0})
        save_checkpoint(tmp_path / "checkpoint.pt", {"w": torch.zeros(2)}, {"seed": 0})
        write_json(tmp_path / "summary.json", {"objective": 2.0})       # replaced: same mode
    assert {p.name: oct(mode(p)) for p in tmp_path.iterdir()} == {
        "summary.json": oct(expected), "checkpoint.pt": oct(expected)}   # no temporary left
    assert load_checkpoint(tmp_path / "checkpoint.pt")["config"] == {"seed": 0}


def test_a_runs_files_are_readable_by_others_under_umask_022(tmp_path):
    """``stat`` of every file a tiny pendulum run writes (summary, checkpoint, figures, TensorBoard
    events) after the run under umask 022: 0644."""
    with umask(0o022):
        train(make_cfg("population=2", "trials=2", "env.trial_time=1.0",
                       "logger.progress_every=0"), tmp_path)
    files = {str(p.relative_to(tmp_path)): mode(p) for p in tmp_path.rglob("*") if p.is_file()}
    assert {"summary.json", "checkpoint.pt"} <= set(files)
    assert {name: oct(m) for name, m in files.items() if m != 0o644} == {}
