"""Shared helpers of the docking tests."""

from __future__ import annotations

import torch

from tests.conftest import make_cfg
from torch_ctrl.systems.docking.params import DockingParams, from_config
from torch_ctrl.systems.docking.simulator import DockingSim


def params(*overrides: str) -> DockingParams:
    """Docking parameters of ``experiment=docking_pd`` with ``overrides``."""
    return from_config(make_cfg("experiment=docking_pd", *overrides).env)


def sim(*overrides: str, population: int = 2, seed: int = 0) -> DockingSim:
    """A float64 simulator of the default docking env with ``overrides``."""
    return DockingSim(params(*overrides), population, seed, torch.float64)
