"""The states a trainer visited, collected between the trials at which a map is fitted."""

from __future__ import annotations

import torch


class VisitBuffer:
    """Collects the states a trainer recorded (``trainer.trajectory``, a list of per-step
    ``(x (P, n), u (P, m))``, kept with ``record_trajectory=True``) since the last ``drain``.

    Each reader (the SOM monitor) keeps its own read position, so several can share one
    trajectory (SOM placement reads per learner at each learner's trial end instead).
    """

    def __init__(self) -> None:
        self._cursor = 0
        self._chunks: list[torch.Tensor] = []

    def collect(self, trainer) -> None:
        """Append the steps recorded since the last call, as ``(P, T, n)``."""
        steps = trainer.trajectory[self._cursor:]
        self._cursor = len(trainer.trajectory)
        if steps:
            self._chunks.append(torch.stack([x for x, _ in steps], dim=1))

    def __bool__(self) -> bool:
        return bool(self._chunks)

    def drain(self) -> torch.Tensor:
        """Every collected state, ``(P, T, n)``, and empty the buffer."""
        states = torch.cat(self._chunks, dim=1)
        self._chunks = []
        return states
