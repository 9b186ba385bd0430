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
