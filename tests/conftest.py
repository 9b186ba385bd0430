"""Shared test helpers: compose the project's Hydra config and run tiny experiments."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir

os.environ.setdefault("MPLBACKEND", "Agg")
CONF = str(Path(__file__).resolve().parents[1] / "conf")
torch.set_num_threads(1)


def auto_compiles_with(monkeypatch, compile_fn) -> None:
    """``trainer.compile=auto`` decides to compile after 3 probe steps (no remembered compile
    time or saved step: a compile assumed free), with ``torch.compile`` replaced by
    ``compile_fn``."""
    from torch_ctrl.trainers import compiled
    monkeypatch.setattr(compiled, "PROBE_STEPS", 3)
    monkeypatch.setattr(compiled, "COLD_COMPILE_S", 0.0)
    monkeypatch.setattr(compiled.Plan, "_recall", lambda self: None)
    monkeypatch.setattr(compiled.Plan, "_preload", lambda self: None)
    monkeypatch.setattr(compiled.torch, "compile", compile_fn)


def make_cfg(*overrides: str):
    """The composed config of ``python train.py <overrides>``; eager unless the overrides say
    ``trainer.compile`` (a test's run time must not depend on a remembered compile time)."""
    if not any(o.lstrip("+").startswith("trainer.compile=") for o in overrides):
        overrides = (*overrides, "trainer.compile=false")
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("config", overrides=list(overrides))


@pytest.fixture
def cfg_factory():
    return make_cfg
