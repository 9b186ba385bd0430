"""The map's settings (config group ``som``) and ``fit``: train a population of maps from them.

Keys of a ``som`` config node (see ``docs/som.md``): ``rule`` (``online`` | ``batch``), ``lattice``
(``hexagonal`` | ``rectangular``), ``kernel`` (``gaussian`` | ``bubble``), ``init`` (``pca`` |
``random``), ``epochs``, ``alpha`` and ``width`` (each ``{schedule, start, end}``). The lattice size
belongs to each use of a map (a figure, a monitor), not to the group.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from omegaconf import DictConfig

from torch_ctrl.config import require_choice, require_number, require_positive_int
from torch_ctrl.errors import ConfigError
from torch_ctrl.som import kernels
from torch_ctrl.som.data import check_data
from torch_ctrl.som.lattice import LATTICES, Lattice
from torch_ctrl.som.map import (SelfOrganisingMap, generators, init_pca, init_random,
                                sample_order, train_batch, train_online)
from torch_ctrl.som.schedules import SCHEDULES, Schedule

RULES = ("online", "batch")
INITS = ("pca", "random")


@dataclass(frozen=True)
class SOMSettings:
    """How to train a map (everything but its size)."""

    rule: str = "batch"
    lattice: str = "hexagonal"
    kernel: str = "gaussian"
    init: str = "pca"
    epochs: int = 20
    alpha: Schedule = field(default_factory=lambda: Schedule("linear", 0.5, 0.0))
    width: Schedule = field(default_factory=lambda: Schedule("linear", 1.0, 0.1))


def validate(cfg: DictConfig, key: str = "som") -> SOMSettings:
    """Check the ``som`` node at ``key`` of ``cfg``; ``ConfigError`` names the bad key."""
    rule = require_choice(cfg, f"{key}.rule", RULES)
    lattice = require_choice(cfg, f"{key}.lattice", LATTICES)
    kernel = require_choice(cfg, f"{key}.kernel", tuple(kernels.KERNELS))
    init = require_choice(cfg, f"{key}.init", INITS)
    epochs = require_positive_int(cfg, f"{key}.epochs")
    schedules = {}
    for name in ("alpha", "width"):
        kind = require_choice(cfg, f"{key}.{name}.schedule", SCHEDULES)
        start = require_number(cfg, f"{key}.{name}.start", gt=0)
        end = require_number(cfg, f"{key}.{name}.end", ge=0)
        try:
            schedules[name] = Schedule(kind, float(start), float(end))
        except ValueError as exc:
            raise ConfigError(f"{key}.{name}: {exc}") from exc
    if schedules["alpha"].start > 1:
        raise ConfigError(f"{key}.alpha.start={schedules['alpha'].start} is invalid: the learning "
                          "rate must be in (0, 1] (eq. 4.5)")
    return SOMSettings(rule, lattice, kernel, init, epochs, schedules["alpha"], schedules["width"])


def require_lattice(cfg: DictConfig, key: str) -> tuple[int, int]:
    """``cfg.key.rows`` and ``cfg.key.cols``: integers >= 1."""
    return require_positive_int(cfg, f"{key}.rows"), require_positive_int(cfg, f"{key}.cols")


def fit(data: torch.Tensor, rows: int, cols: int, settings: SOMSettings, seed: int = 0,
        population: int = 1, initial: torch.Tensor | None = None) -> SelfOrganisingMap:
    """Train ``population`` maps of ``rows x cols`` nodes on ``data`` (``(N, n)`` shared or
    ``(P, N, n)`` one set per map), map ``i`` with seed ``seed + i``. ``initial (P, m, n)``: start
    from these reference vectors instead of ``settings.init`` (a warm start)."""
    lattice = Lattice(rows, cols, settings.lattice)
    data = check_data(data, population)
    gens = generators(seed, population)
    if initial is not None:
        som = SelfOrganisingMap(lattice, check_data(initial, population, data.shape[2]).clone())
    elif settings.init == "pca":
        som = init_pca(lattice, data)
    else:
        som = init_random(lattice, data, gens)
    kernel = kernels.get(settings.kernel)
    if settings.rule == "batch":
        return train_batch(som, data, kernel, settings.width, settings.epochs)
    order = sample_order(data.shape[1], settings.epochs, gens)
    return train_online(som, data, kernel, settings.alpha, settings.width, order)
