"""The visited states and actions a trainer records for its hooks, bounded and checkpointed.

A ``Trajectory`` is indexed by *global* step numbers: ``len(t)`` is the number of steps recorded
since the run began, ``t[a:b]`` the steps ``a..b-1`` (negative indices count from the end), as if
it were the whole list. ``trim(before)`` forgets the steps before ``before``; the trainer trims to
what its hooks still need (each hook with ``trajectory_needed_from(trainer)``), so a run's memory
does not grow with its trials (SOM placement needs the states since each learner's last
placement, the SOM monitor those since its last fit), and the kept tail is in the checkpoint.
"""

from __future__ import annotations

import torch


class Trajectory:
    """Recorded ``(x (P, n), u (P, m))`` per step, globally indexed, trimmable."""

    def __init__(self) -> None:
        self.steps: list[tuple[torch.Tensor, torch.Tensor]] = []
        self.base = 0                       # global index of steps[0]

    def append(self, step: tuple[torch.Tensor, torch.Tensor]) -> None:
        self.steps.append(step)

    def __len__(self) -> int:
        return self.base + len(self.steps)

    def __iter__(self):
        """The kept steps, oldest first."""
        return iter(self.steps)

    def __getitem__(self, index: int | slice):
        n = len(self)
        if isinstance(index, int):
            i = n + index if index < 0 else index
            if not self.base <= i < n:
                raise IndexError(f"trajectory step {index} is not kept (kept {self.base}..{n})")
            return self.steps[i - self.base]
        if index.step not in (None, 1):
            raise TypeError("a Trajectory is read by unit-step slices of global step numbers")
        start = self.base if index.start is None else (
            max(n + index.start, 0) if index.start < 0 else index.start)
        stop = n if index.stop is None else (n + index.stop if index.stop < 0 else index.stop)
        if start < self.base:
            raise IndexError(f"trajectory step {start} was trimmed (kept from {self.base})")
        return self.steps[start - self.base:max(stop - self.base, 0)]

    def trim(self, before: int) -> None:
        """Forget the steps before global step ``before``."""
        drop = min(max(before - self.base, 0), len(self.steps))
        del self.steps[:drop]
        self.base += drop

    def state_dict(self) -> dict:
        return {"base": self.base, "steps": list(self.steps)}

    def load_state_dict(self, state: dict) -> None:
        self.base, self.steps = state["base"], list(state["steps"])
