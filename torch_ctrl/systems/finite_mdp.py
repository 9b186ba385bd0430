"""A finite Markov decision process as tensors (thesis section 2.1.2, eq. 2.2-2.3).

The one-step dynamics are data: ``transitions[x, u, x']`` is ``P^u_{xx'}`` (2.2) and
``rewards[x, u, x']`` is ``R^u_{xx'}`` (2.3). Sampling is a pure function of a batch of states,
actions and uniform random numbers, so a population of learners steps in one call and each learner
draws its randomness from its own generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


def sample_categorical(probs: torch.Tensor, rand: torch.Tensor) -> torch.Tensor:
    """Index drawn from each row of ``probs`` (``(..., n)``) by inverse-CDF of ``rand`` (``(...)``,
    uniform in [0, 1)); returns a long tensor of shape ``rand.shape``."""
    cdf = probs.cumsum(-1)
    index = (cdf <= rand.unsqueeze(-1).to(cdf.dtype)).sum(-1)
    return index.clamp_max(probs.shape[-1] - 1)


@dataclass(frozen=True)
class FiniteMDP:
    """An episodic finite MDP.

    Attributes:
        transitions: ``(S, A, S)`` probabilities ``P^u_{xx'}``; each row of a non-terminal state
            sums to 1. Rows of terminal states are never used.
        rewards: ``(S, A, S)`` expected rewards ``R^u_{xx'}`` of each transition.
        terminal: ``(S,)`` bool, the absorbing states that end an episode (their value is 0).
        start: ``(S,)`` probabilities of the first state of an episode (no mass on terminals).
        state_names, action_names: labels for tables and figures.
        state_coordinates: optional ``(S, d)`` position of each state in a space with a metric
            (the random walk's index, the grid world's ``(row, col)``), for learners that
            generalise between nearby states (the SOM of Q-KOHEN, thesis 2.5).
        action_coordinates: optional ``(A, e)`` position of each action (its move), likewise.
    """

    transitions: torch.Tensor
    rewards: torch.Tensor
    terminal: torch.Tensor
    start: torch.Tensor
    state_names: tuple[str, ...]
    action_names: tuple[str, ...]
    state_coordinates: torch.Tensor | None = None
    action_coordinates: torch.Tensor | None = None

    def __post_init__(self) -> None:
        s, a = len(self.state_names), len(self.action_names)
        for name, tensor, shape in (("transitions", self.transitions, (s, a, s)),
                                    ("rewards", self.rewards, (s, a, s)),
                                    ("terminal", self.terminal, (s,)), ("start", self.start, (s,))):
            if tuple(tensor.shape) != shape:
                raise ValueError(f"FiniteMDP.{name} has shape {tuple(tensor.shape)}, "
                                 f"expected {shape} for {s} states and {a} actions")
        for name, tensor, rows in (("state_coordinates", self.state_coordinates, s),
                                   ("action_coordinates", self.action_coordinates, a)):
            if tensor is not None and (tensor.dim() != 2 or tensor.shape[0] != rows):
                raise ValueError(f"FiniteMDP.{name} has shape {tuple(tensor.shape)}, "
                                 f"expected ({rows}, d)")
        if self.terminal.dtype != torch.bool:
            raise ValueError("FiniteMDP.terminal must be a bool tensor")
        if bool(self.terminal.all()):
            raise ValueError("FiniteMDP has no non-terminal state")
        if bool((self.transitions < 0).any()) or bool((self.start < 0).any()):
            raise ValueError("FiniteMDP probabilities must be >= 0")
        row_sums = self.transitions[~self.terminal].sum(-1)
        if not torch.allclose(row_sums, torch.ones_like(row_sums), atol=1e-6):
            bad = [self.state_names[i] for i in (~self.terminal).nonzero().flatten().tolist()]
            raise ValueError("FiniteMDP.transitions rows of non-terminal states must sum to 1 "
                             f"(states {bad}, sums {row_sums.tolist()})")
        if abs(float(self.start.sum()) - 1.0) > 1e-6:
            raise ValueError(f"FiniteMDP.start must sum to 1, sums to {float(self.start.sum())}")
        if bool((self.start[self.terminal] > 0).any()):
            raise ValueError("FiniteMDP.start puts probability on a terminal state")

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def n_actions(self) -> int:
        return len(self.action_names)

    def to(self, dtype: torch.dtype, device: torch.device | str = "cpu") -> FiniteMDP:
        """The same MDP with its float tensors in ``dtype`` on ``device``."""
        def move(t: torch.Tensor | None) -> torch.Tensor | None:
            return None if t is None else t.to(device, dtype)

        return FiniteMDP(self.transitions.to(device, dtype), self.rewards.to(device, dtype),
                         self.terminal.to(device), self.start.to(device, dtype),
                         self.state_names, self.action_names, move(self.state_coordinates),
                         move(self.action_coordinates))

    def sample_start(self, rand: torch.Tensor) -> torch.Tensor:
        """First states ``(P,)`` of new episodes drawn from ``start`` with uniforms ``rand``."""
        return sample_categorical(self.start.expand(*rand.shape, -1), rand)

    def step(self, x: torch.Tensor, u: torch.Tensor,
             rand: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """One transition of the batch (eq. 2.1): next states ``x'`` and rewards ``r``, each
        ``(P,)``, for states ``x`` and actions ``u`` (long ``(P,)``) and uniforms ``rand``."""
        x_next = sample_categorical(self.transitions[x, u], rand)
        return x_next, self.rewards[x, u, x_next]
