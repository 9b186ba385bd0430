"""Per-learner random numbers: learner ``i`` of a population draws from its own
``torch.Generator`` seeded ``seed + i``, in blocks, so a population run reproduces each learner's
population-1 run exactly (docs/architecture.md#population-contract)."""

from __future__ import annotations

import torch

# Seed offset of a learner's own stream (Dyna-Q's planning, Q-KOHEN's initial map): learner ``i``
# seeds it ``seed + i + LEARNER_STREAM``, apart from its episode stream ``seed + i``.
LEARNER_STREAM = 2**32


class PerLearnerUniforms:
    """Rows of ``width`` uniforms in [0, 1) per step, ``(P, width)`` float64.

    Each learner's generator is drawn ``block`` rows at a time, whatever the population size, so
    learner ``i`` sees the same sequence in any population.
    """

    def __init__(self, seed: int, population: int, width: int, block: int = 4096,
                 device: torch.device | str = "cpu") -> None:
        self.generators = [torch.Generator().manual_seed(seed + i) for i in range(population)]
        self.width, self.block, self.device = width, block, torch.device(device)
        self._rows = torch.empty(population, 0, width, dtype=torch.float64)
        self._next = 0

    def next(self) -> torch.Tensor:
        """The next ``(P, width)`` uniforms."""
        if self._next == self._rows.shape[1]:
            self._rows = torch.stack([torch.rand(self.block, self.width, generator=g,
                                                 dtype=torch.float64) for g in self.generators]
                                     ).to(self.device)
            self._next = 0
        row = self._rows[:, self._next]
        self._next += 1
        return row
