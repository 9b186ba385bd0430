"""Shared helpers of the docking tests."""

from __future__ import annotations

import torch

from tests.conftest import make_cfg
from torch_ctrl.experiments._docking_config import from_config
from torch_ctrl.systems.docking.params import DockingParams
from torch_ctrl.systems.docking.simulator import DockingSim


def params(*overrides: str) -> DockingParams:
    """Docking parameters of ``experiment=docking_pd`` with ``overrides``."""
    return from_config(make_cfg("experiment=docking_pd", *overrides).env)


def sim(*overrides: str, population: int = 2, seed: int = 0) -> DockingSim:
    """A float64 simulator of the default docking env with ``overrides``."""
    return DockingSim(params(*overrides), population, seed, torch.float64)


def run(cfg):
    """Build and run the docking run of ``cfg`` without outputs: (trainer, recorder)."""
    from torch_ctrl.experiments.docking import build_run
    trainer, recorder, _, _ = build_run(cfg)
    trainer.run()
    return trainer, recorder


def records(trainer, sim: int) -> list[dict]:
    """The finished trials of simulation ``sim`` (its y-axis learner's history)."""
    h, j = trainer.history, 2 * sim
    return [{m: float(h[m][j, k]) for m in h.data} for k in range(int(trainer.completed[j]))]
