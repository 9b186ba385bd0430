"""The random walk of thesis section 2.6 (after Sutton and Barto).

``A <- B <-> C <-> D <-> E <-> F -> G``: non-terminal states B..F between terminals A and G.
Entering G gives reward +1, every other transition 0; episodes start at C. For control, action
``1 (left)`` moves one state left and ``2 (right)`` one state right, deterministically; the policy
evaluated by TD(0) picks each with probability 1/2 (``torch_ctrl.tabular.policy.uniform_policy``),
which gives the true values ``k / (n + 1)`` for the k-th non-terminal state (1/6 .. 5/6).
State ``k`` (A = 0) has coordinate ``k``, the actions their moves ``-1`` and ``+1``.
"""

from __future__ import annotations

import string

import torch

from torch_ctrl.systems.finite_mdp import FiniteMDP

LEFT, RIGHT = 0, 1
ACTION_NAMES = ("1 (left)", "2 (right)")


def state_names(n_states: int) -> tuple[str, ...]:
    """Letters A, B, ... for the ``n_states + 2`` states (terminals first and last); ``S0, S1, ..``
    when there are more than 26."""
    total = n_states + 2
    if total <= len(string.ascii_uppercase):
        return tuple(string.ascii_uppercase[:total])
    return tuple(f"S{i}" for i in range(total))


def random_walk_mdp(n_states: int = 5, start: str = "C", left_reward: float = 0.0,
                    right_reward: float = 1.0, dtype: torch.dtype = torch.float64) -> FiniteMDP:
    """The random walk with ``n_states`` non-terminal states, starting at state ``start``."""
    if n_states < 1:
        raise ValueError(f"n_states={n_states} is invalid: must be >= 1")
    names = state_names(n_states)
    if start not in names[1:-1]:
        raise ValueError(f"start={start!r} is invalid: must be a non-terminal state, one of "
                         f"{list(names[1:-1])}")
    total = n_states + 2
    transitions = torch.zeros(total, 2, total, dtype=dtype)
    rewards = torch.zeros(total, 2, total, dtype=dtype)
    for x in range(1, total - 1):
        transitions[x, LEFT, x - 1] = 1.0
        transitions[x, RIGHT, x + 1] = 1.0
    rewards[1, LEFT, 0] = left_reward
    rewards[total - 2, RIGHT, total - 1] = right_reward
    terminal = torch.zeros(total, dtype=torch.bool)
    terminal[[0, total - 1]] = True
    start_probs = torch.zeros(total, dtype=dtype)
    start_probs[names.index(start)] = 1.0
    coordinates = torch.arange(total, dtype=dtype).unsqueeze(-1)
    moves = torch.tensor([[-1.0], [1.0]], dtype=dtype)
    return FiniteMDP(transitions, rewards, terminal, start_probs, names, ACTION_NAMES,
                     coordinates, moves)
