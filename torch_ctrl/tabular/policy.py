"""Action selection for tabular learners: greedy sets, epsilon-greedy (thesis eq. 2.26), and
sampling from a fixed policy ``pi(x, u)`` (eq. 2.7).

Every function draws its randomness from uniforms passed in (one row per learner), so a population
shares one call and each learner keeps its own random stream.
"""

from __future__ import annotations

import torch

from torch_ctrl.systems.finite_mdp import FiniteMDP, sample_categorical


def uniform_policy(mdp: FiniteMDP) -> torch.Tensor:
    """The equiprobable policy ``pi(x, u) = 1 / |U|``, ``(S, A)``."""
    return torch.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions,
                      dtype=mdp.transitions.dtype, device=mdp.transitions.device)


def greedy_mask(q: torch.Tensor) -> torch.Tensor:
    """``True`` where an action ties for ``max_u Q(x, u)`` (last dim is the action)."""
    return q == q.max(-1, keepdim=True).values


def pick(mask: torch.Tensor, rand: torch.Tensor) -> torch.Tensor:
    """A uniformly chosen ``True`` index of each row of ``mask`` (``(P, A)``, each row with at least
    one ``True``), chosen by the uniforms ``rand`` (``(P,)``)."""
    count = mask.sum(-1)
    k = (rand * count).floor().long().clamp_max(count - 1)
    return (mask.cumsum(-1) <= k.unsqueeze(-1)).sum(-1)


def epsilon_greedy(q_x: torch.Tensor, epsilon: float, explore_rand: torch.Tensor,
                   choice_rand: torch.Tensor) -> torch.Tensor:
    """Epsilon-greedy actions (eq. 2.26) for action values ``q_x`` (``(P, A)``).

    With probability ``1 - epsilon`` a greedy action (ties broken uniformly); otherwise, as the
    thesis writes it, an action ``u != u*``: one of the non-greedy actions, uniformly (all actions
    when they all tie).
    """
    greedy = greedy_mask(q_x)
    explore = (explore_rand < epsilon) & (~greedy).any(-1)
    candidates = torch.where(explore.unsqueeze(-1), ~greedy, greedy)
    return pick(candidates, choice_rand)


def sample_policy(pi_x: torch.Tensor, rand: torch.Tensor) -> torch.Tensor:
    """Actions drawn from the rows ``pi(x, .)`` of a fixed policy (``(P, A)``)."""
    return sample_categorical(pi_x, rand)
