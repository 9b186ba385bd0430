"""Decreasing schedules for the learning rate ``alpha(k)`` and the kernel width (thesis 4.2:
"monotonically decreasing functions of time").

Each goes from ``start`` at ``k = 0`` towards ``end`` at ``k = steps`` (the last step used is
``steps - 1``, as in MiniSom):

- ``linear``: ``start + (end - start) k / steps``
- ``exponential``: ``start (end / start)^(k / steps)`` (``end > 0``)
- ``inverse``: ``start / (1 + (start / end - 1) k / steps)`` (``end > 0``)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

SCHEDULES = ("linear", "exponential", "inverse")


@dataclass(frozen=True)
class Schedule:
    """A decreasing schedule of kind ``kind`` from ``start`` to ``end``."""

    kind: str
    start: float
    end: float

    def __post_init__(self) -> None:
        if self.kind not in SCHEDULES:
            raise ValueError(f"schedule={self.kind!r} is invalid: must be one of "
                             f"{list(SCHEDULES)}")
        if not (math.isfinite(self.start) and math.isfinite(self.end)
                and self.start > 0 and 0 <= self.end <= self.start):
            raise ValueError(f"schedule start={self.start!r}, end={self.end!r} is invalid: "
                             "must be finite with start > 0 and 0 <= end <= start")
        if self.kind != "linear" and self.end == 0:
            raise ValueError(f"schedule {self.kind!r} needs end > 0 (got end=0)")

    def values(self, steps: int) -> torch.Tensor:
        """The schedule at ``k = 0 .. steps - 1``, float64 tensor of shape ``(steps,)``."""
        frac = torch.arange(steps, dtype=torch.float64) / steps
        if self.kind == "linear":
            return self.start + (self.end - self.start) * frac
        if self.kind == "exponential":
            return self.start * (self.end / self.start) ** frac
        return self.start / (1.0 + (self.start / self.end - 1.0) * frac)
