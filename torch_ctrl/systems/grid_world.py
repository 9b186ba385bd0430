"""A small grid world (Sutton and Barto, Example 4.1), the second finite MDP of the tabular package.

Cells of a ``rows x cols`` grid, numbered row by row; the corner cells ``(0, 0)`` and
``(rows-1, cols-1)`` are terminal. Actions up, right, down, left move one cell; a move off the grid
leaves the state unchanged. With ``slip > 0`` the move goes in a uniformly random direction with
probability ``slip`` (a stochastic MDP). Every transition gives ``step_reward``; episodes start
in a uniformly random non-terminal cell. Under the equiprobable policy with gamma = 1 and the 4x4
grid the values are the integers of Sutton and Barto's Figure 4.1 (0, -14, -20, -22, ...).
A cell's coordinates are ``(row, col)``, an action's its move ``(d row, d col)``.
"""

from __future__ import annotations

import torch

from torch_ctrl.systems.finite_mdp import FiniteMDP

MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1))
ACTION_NAMES = ("up", "right", "down", "left")


def grid_world_mdp(rows: int = 4, cols: int = 4, step_reward: float = -1.0, slip: float = 0.0,
                   dtype: torch.dtype = torch.float64) -> FiniteMDP:
    """The grid world with terminal corners ``(0, 0)`` and ``(rows-1, cols-1)``."""
    if rows < 1 or cols < 2:
        raise ValueError(f"grid {rows}x{cols} is invalid: needs rows >= 1 and cols >= 2")
    if not 0.0 <= slip <= 1.0:
        raise ValueError(f"slip={slip} is invalid: must be in [0, 1]")
    n = rows * cols
    transitions = torch.zeros(n, len(MOVES), n, dtype=dtype)
    for x in range(n):
        r, c = divmod(x, cols)
        for u in range(len(MOVES)):
            for v, (dr, dc) in enumerate(MOVES):
                p = (1.0 - slip) * (u == v) + slip / len(MOVES)
                rr, cc = r + dr, c + dc
                target = rr * cols + cc if 0 <= rr < rows and 0 <= cc < cols else x
                transitions[x, u, target] += p
    terminal = torch.zeros(n, dtype=torch.bool)
    terminal[[0, n - 1]] = True
    start = (~terminal).to(dtype) / float((~terminal).sum())
    names = tuple(f"({r},{c})" for r in range(rows) for c in range(cols))
    rewards = torch.full((n, len(MOVES), n), step_reward, dtype=dtype)
    cells = torch.tensor([divmod(x, cols) for x in range(n)], dtype=dtype)
    return FiniteMDP(transitions, rewards, terminal, start, names, ACTION_NAMES, cells,
                     torch.tensor(MOVES, dtype=dtype))
