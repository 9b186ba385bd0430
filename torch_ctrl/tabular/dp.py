"""Dynamic programming for finite MDPs (thesis section 2.2.1): the exact values that the sampled
learners are compared with.

Synchronous full backups until the largest change is below ``tol``. Terminal states have value 0.
"""

from __future__ import annotations

import torch

from torch_ctrl.systems.finite_mdp import FiniteMDP


def backup(mdp: FiniteMDP, v: torch.Tensor, gamma: float) -> torch.Tensor:
    """``Q(x, u) = sum_x' P^u_{xx'} [R^u_{xx'} + gamma V(x')]`` (inner sum of eq. 2.12 and 2.22),
    ``(S, A)``; rows of terminal states are 0."""
    v = torch.where(mdp.terminal, torch.zeros_like(v), v)
    q = (mdp.transitions * (mdp.rewards + gamma * v)).sum(-1)
    return torch.where(mdp.terminal.unsqueeze(-1), torch.zeros_like(q), q)


def _iterate(update, start: torch.Tensor, tol: float, max_sweeps: int, what: str) -> torch.Tensor:
    current = start
    for _ in range(max_sweeps):
        new = update(current)
        if float((new - current).abs().max()) < tol:
            return new
        current = new
    raise RuntimeError(f"{what} did not converge to {tol} in {max_sweeps} sweeps (with gamma = 1 "
                       "every policy must reach a terminal state)")


def policy_evaluation(mdp: FiniteMDP, pi: torch.Tensor, gamma: float, tol: float = 1e-12,
                      max_sweeps: int = 100_000) -> torch.Tensor:
    """``V^pi`` (``(S,)``) by iterating the Bellman equation (2.12) for the policy ``pi``
    (``(S, A)``)."""
    return _iterate(lambda v: (pi * backup(mdp, v, gamma)).sum(-1),
                    torch.zeros(mdp.n_states, dtype=mdp.transitions.dtype), tol, max_sweeps,
                    "policy evaluation")


def q_value_iteration(mdp: FiniteMDP, gamma: float, tol: float = 1e-12,
                      max_sweeps: int = 100_000) -> torch.Tensor:
    """``Q*`` (``(S, A)``) by iterating the Bellman optimality equation (2.23-2.24)."""
    return _iterate(lambda q: backup(mdp, q.max(-1).values, gamma),
                    torch.zeros(mdp.n_states, mdp.n_actions, dtype=mdp.transitions.dtype), tol,
                    max_sweeps, "Q value iteration")


def optimal_actions(q_star: torch.Tensor, tol: float = 1e-9) -> torch.Tensor:
    """``True`` for the actions within ``tol`` of ``max_u Q*(x, u)`` (an optimal policy may pick
    any of them), ``(S, A)``."""
    return q_star >= q_star.max(-1, keepdim=True).values - tol
