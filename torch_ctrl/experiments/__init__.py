"""Experiments: one module per kind of run (``cfg.task``), each with

- ``validate(cfg) -> None``: range checks right after compose, raising ``ConfigError`` that names
  the key, before anything is built;
- ``run(cfg, run_dir) -> dict``: build the objects, run, write outputs into ``run_dir``, and
  return the summary (also written as ``run_dir/summary.json``).

``train.py`` picks the module by ``cfg.task`` (``pendulum``, ``random_walk``, ``docking``,
``som_figures`` ...), so adding a task is adding a module here and an ``experiment/`` preset.
"""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path
from types import ModuleType

import torch
from omegaconf import DictConfig

from torch_ctrl.config import check_common
from torch_ctrl.errors import ConfigError


def tasks() -> list[str]:
    """Names of the available tasks (the modules of this package)."""
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))


def get(task: str) -> ModuleType:
    """The experiment module for ``task``; ``ConfigError`` naming ``task`` if there is none."""
    if task not in tasks():
        raise ConfigError(f"task={task!r} is unknown: must be one of {tasks()}")
    return importlib.import_module(f"{__name__}.{task}")


def validate(cfg: DictConfig) -> ModuleType:
    """Run the shared and the task's own checks; return the task module."""
    if "task" not in cfg:
        raise ConfigError("task is required (which experiment to run)")
    module = get(cfg.task)
    check_common(cfg)
    module.validate(cfg)
    return module


def run(cfg: DictConfig, run_dir: str | Path) -> dict:
    """Validate ``cfg`` and run its task into ``run_dir``; returns the summary."""
    module = validate(cfg)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    Path(run_dir).mkdir(parents=True, exist_ok=True)
    return module.run(cfg, Path(run_dir))
