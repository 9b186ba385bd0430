"""A replay buffer of the population's own transitions, for models fitted to data (docs/fvi.md,
"Models fitted to data").

Each learner keeps its own transitions ``(x, u, r, x')`` (the state, the action held over the
step, the reward rate, the state a step ``dt`` later) in rows of ``(P, capacity, ...)`` tensors,
the oldest overwritten once full. A step that restarts a learner's trial is not a transition of
the dynamics (its ``x'`` is the new start, or a Gymnasium reset's observation) and is not stored;
a failure that goes on (a penalty phase) and a time limit's last step before it are. Every
``holdout``-th stored transition of a learner is kept out of the fit, for the model's held-out
error.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

FIELDS = ("x", "u", "r", "x_next")


class ReplayBuffer:
    """``P`` learners' transitions (module docstring).

    Args:
        population: learners ``P``.
        capacity: transitions kept per learner.
        state_dim, action_dim: ``n``, ``m``.
        holdout: every ``holdout``-th transition is held out of the fit (0: none).
    """

    def __init__(self, population: int, capacity: int, state_dim: int, action_dim: int,
                 dtype: torch.dtype, device: torch.device, holdout: int = 10) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        P = population
        self.P, self.capacity, self.holdout = P, capacity, holdout
        self.data = {"x": torch.zeros(P, capacity, state_dim, dtype=dtype, device=device),
                     "u": torch.zeros(P, capacity, action_dim, dtype=dtype, device=device),
                     "r": torch.zeros(P, capacity, dtype=dtype, device=device),
                     "x_next": torch.zeros(P, capacity, state_dim, dtype=dtype, device=device)}
        self.added = torch.zeros(P, dtype=torch.long)      # transitions ever stored, per learner

    def add(self, x: torch.Tensor, u: torch.Tensor, r: torch.Tensor, x_next: torch.Tensor,
            keep: torch.Tensor) -> None:
        """Store one step of every learner where ``keep`` ``(P,)`` is true."""
        rows = keep.cpu().nonzero().flatten()
        if len(rows) == 0:
            return
        slots = self.added[rows] % self.capacity
        dev = self.data["x"].device
        for name, value in zip(FIELDS, (x, u, r, x_next)):
            self.data[name][rows.to(dev), slots.to(dev)] = value.detach()[rows.to(value.device)
                                                                          ].to(dev)
        self.added[rows] += 1

    @property
    def size(self) -> torch.Tensor:
        """``(P,)`` transitions held per learner."""
        return self.added.clamp(max=self.capacity)

    def _held_out(self, slots: torch.Tensor) -> torch.Tensor:
        return (slots % self.holdout == 0) if self.holdout else torch.zeros_like(slots,
                                                                                 dtype=torch.bool)

    def sample(self, generators: Sequence[torch.Generator], n: int, fit: bool = True
               ) -> dict[str, torch.Tensor]:
        """``n`` transitions per learner ``(P, n, ...)``, uniform over its stored ones (with
        replacement), each learner from its own generator: the fit's (``fit``) or the held-out
        ones. Every learner must hold at least one of the kind asked for."""
        idx = torch.stack([self._draw(g, int(s), n, fit) for g, s in zip(generators,
                                                                           self.size)])
        idx = idx.to(self.data["x"].device)
        out = {}
        for name, t in self.data.items():
            view = idx.view(*idx.shape, *([1] * (t.dim() - 2))).expand(-1, -1, *t.shape[2:])
            out[name] = t.gather(1, view)
        return out

    def _draw(self, g: torch.Generator, size: int, n: int, fit: bool) -> torch.Tensor:
        slots = torch.arange(size)
        pool = slots[self._held_out(slots) != fit]
        if len(pool) == 0:
            raise ValueError(f"no {'fitting' if fit else 'held-out'} transitions in the buffer "
                             f"(it holds {size})")
        return pool[torch.randint(len(pool), (n,), generator=g)]

    def states(self, generators: Sequence[torch.Generator], n: int) -> torch.Tensor:
        """``(P, n, state_dim)``: visited states, uniform over each learner's buffer."""
        return self.sample(generators, n, fit=True)["x"]

    def state_dict(self) -> dict:
        """The filled slots only (a checkpoint of a short run stays small)."""
        held = int(self.size.max()) if self.P else 0
        return {"data": {name: t[:, :held] for name, t in self.data.items()},
                "added": self.added}

    def load_state_dict(self, state: dict) -> None:
        for name in FIELDS:
            saved = state["data"][name]
            self.data[name][:, :saved.shape[1]].copy_(saved)
        self.added = state["added"].clone()
