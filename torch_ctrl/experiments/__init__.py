"""Experiments: one module per kind of run (``cfg.task``), each with

- ``USES``: the top-level config nodes it reads besides the shared ``COMMON`` keys (its groups
  such as ``env``, ``learner``, ``logger``; its own top-level keys; ``resume`` if it resumes),
  or ``uses(cfg)`` returning them where they depend on the config (docking: on the policy);
- ``validate(cfg) -> None``: range checks right after compose, raising ``ConfigError`` that names
  the key, before anything is built; it reads every key the run uses through
  ``torch_ctrl.config.require`` / ``select``;
- ``run(cfg, run_dir) -> dict``: build the objects, run, write outputs into ``run_dir``, and
  return the summary (also written as ``run_dir/summary.json``), with the sweep objective
  ``objective`` and its ``objective_direction`` (``maximize`` or ``minimize``).

Every key is read or refused: after the task's ``validate``, a node outside ``COMMON + USES`` (a
group the task does not use, ``resume`` for a task that cannot resume, an appended ``+key``) and a
leaf inside a used group that ``validate`` did not read (``+learner.eta=5``) are a ``ConfigError``
naming them, so a run's saved config holds only what the run used.

``train.py`` picks the module by ``cfg.task`` (``ct``, ``random_walk``, ``docking``,
``som_figures`` ...), so adding a task is adding a module here and an ``experiment/`` preset.
"""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path
from types import ModuleType

import torch
from omegaconf import DictConfig

from torch_ctrl.config import check_common, is_read, leaves, require, track_reads
from torch_ctrl.errors import ConfigError
from torch_ctrl.trainers import compiled

COMMON = ("task", "seed", "population", "trials", "device", "dtype", "threads", "trainer")


def tasks() -> list[str]:
    """Names of the available tasks (the modules of this package)."""
    return sorted(m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_"))


def get(task: str) -> ModuleType:
    """The experiment module for ``task``; ``ConfigError`` naming ``task`` if there is none."""
    if task not in tasks():
        raise ConfigError(f"task={task!r} is unknown: must be one of {tasks()}")
    return importlib.import_module(f"{__name__}.{task}")


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def unread(cfg: DictConfig, task: str, uses: tuple[str, ...], reads: set[str]) -> list[str]:
    """One line per node or key of ``cfg`` that task ``task`` (reading the top-level nodes
    ``COMMON + uses``; ``reads``: the keys its ``validate`` read) would ignore."""
    allowed = set(COMMON) | set(uses)
    by_node: dict[str, dict[str, object]] = {}
    for key, value in leaves(cfg).items():
        by_node.setdefault(key.split(".")[0], {})[key] = value
    problems = []
    for node, found in by_node.items():
        missed = {k: v for k, v in found.items() if node not in allowed or not is_read(k, reads)}
        if not missed:
            continue
        if node == "resume":
            problems.append(f"resume={_short(found[node])}: task {task} cannot resume from a "
                            f"checkpoint (drop resume)")
        elif set(found) == {node}:
            problems.append(f"{node}={_short(found[node])}: task {task} does not read this key "
                            f"(misspelt, or appended with +?)")
        elif len(missed) == len(found):
            problems.append(f"{node}: task {task} does not use this group here (drop it: "
                            f"{node}=null)")
        else:
            known = sorted({k[len(node) + 1:] for k in reads if k.startswith(node + ".")})
            problems += [f"{key}={_short(value)}: task {task} does not read this key (misspelt, "
                         f"or appended with +? {node} keys it reads: {', '.join(known)})"
                         for key, value in missed.items()]
    return problems


def validate(cfg: DictConfig) -> ModuleType:
    """Run the shared and the task's own checks, then refuse every key the task does not read;
    return the task module."""
    with track_reads() as reads:
        module = get(require(cfg, "task", lambda v: isinstance(v, str), "which experiment to run"))
        check_common(cfg)
        compiled.validate(cfg)
        module.validate(cfg)
    uses = module.uses(cfg) if hasattr(module, "uses") else getattr(module, "USES", None)
    if uses is not None:          # a task without USES has not declared its reads yet
        problems = unread(cfg, cfg.task, tuple(uses), reads)
        if problems:
            raise ConfigError("keys the run would ignore:\n  " + "\n  ".join(problems))
    return module


def run(cfg: DictConfig, run_dir: str | Path) -> dict:
    """Validate ``cfg`` and run its task into ``run_dir``; returns the summary."""
    module = validate(cfg)
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    Path(run_dir).mkdir(parents=True, exist_ok=True)
    return module.run(cfg, Path(run_dir))
