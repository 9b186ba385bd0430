"""Episodes of a population of tabular learners stepping in lockstep (docs/architecture.md#population-contract).

Every learner takes one step per iteration; a learner whose episode ends restarts on its own
(auto-reset) from the MDP's start distribution, so the batch never waits. A learner that has
finished its ``episodes`` keeps stepping without learning until the slowest one is done. Each
learner draws one row of uniforms per step from its own generator (columns: start state,
transition, two for the action), which makes learner ``i`` of a population identical to the
population-1 run with seed ``seed + i``.

After each of its episodes a learner's table is compared with the exact one from dynamic
programming (section 2.2.1): the RMS error over the non-terminal entries and, for action values,
whether its greedy policy is optimal in every non-terminal state.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from torch_ctrl.systems.finite_mdp import FiniteMDP
from torch_ctrl.tabular.learners import TabularLearner
from torch_ctrl.tabular.policy import greedy_mask
from torch_ctrl.tabular.uniforms import PerLearnerUniforms

UNIFORMS_PER_STEP = 4  # start state, transition, explore?, action choice


@dataclass
class EpisodeRecord:
    """Per-learner, per-episode results, each ``(P, episodes)``.

    Attributes:
        rms_error: RMS error of the table against the exact values after each episode.
        greedy_optimal: whether the greedy policy was optimal after each episode (``None`` for
            state-value learners).
        length: steps of each episode.
        returns: undiscounted sum of rewards of each episode.
        steps: lockstep iterations the whole batch ran.
    """

    rms_error: torch.Tensor
    greedy_optimal: torch.Tensor | None
    length: torch.Tensor
    returns: torch.Tensor
    steps: int


def rms_error(table: torch.Tensor, truth: torch.Tensor, terminal: torch.Tensor) -> torch.Tensor:
    """RMS over the non-terminal entries of ``table - truth`` per learner, ``(P,)``."""
    err = (table - truth)[:, ~terminal]
    return err.pow(2).flatten(1).mean(-1).sqrt()


def greedy_is_optimal(q: torch.Tensor, optimal: torch.Tensor,
                      terminal: torch.Tensor) -> torch.Tensor:
    """Per learner, ``True`` when every greedy action (ties included) of every non-terminal state
    is optimal (``optimal``: ``(S, A)`` from ``dp.optimal_actions``), ``(P,)``."""
    wrong = (greedy_mask(q) & ~optimal).any(-1)
    return ~(wrong[:, ~terminal].any(-1))


def run_episodes(mdp: FiniteMDP, learner: TabularLearner, episodes: int,
                 uniforms: PerLearnerUniforms, truth: torch.Tensor,
                 optimal: torch.Tensor | None = None,
                 after_episode: Callable[[int], None] | None = None) -> EpisodeRecord:
    """Run every learner for ``episodes`` episodes.

    Args:
        truth: exact table (``(S,)`` or ``(S, A)``) that the RMS error is measured against.
        optimal: optimal-action mask ``(S, A)``; given, the greedy policy is checked per episode.
        after_episode: called with ``n`` each time the slowest learner completes its ``n``-th
            episode (progress lines).
    """
    p, device = learner.population, learner.table.device
    rms = torch.zeros(p, episodes, dtype=learner.table.dtype, device=device)
    greedy_ok = (torch.zeros(p, episodes, dtype=torch.bool, device=device)
                 if optimal is not None else None)
    lengths = torch.zeros(p, episodes, dtype=torch.long, device=device)
    count = torch.zeros(p, dtype=torch.long, device=device)
    length = torch.zeros(p, dtype=torch.long, device=device)
    returns = torch.zeros(p, episodes, dtype=learner.table.dtype, device=device)
    episode_return = torch.zeros(p, dtype=learner.table.dtype, device=device)
    rand = uniforms.next()
    x = mdp.sample_start(rand[:, 0])
    u = learner.act(x, rand[:, 2:])
    steps = 0
    while bool((count < episodes).any()):
        active = count < episodes
        rand = uniforms.next()
        x_next, r = mdp.step(x, u, rand[:, 1])
        done = mdp.terminal[x_next]
        u_next = learner.act(x_next, rand[:, 2:])
        learner.update(x, u, r, x_next, u_next, done, active.to(learner.table.dtype))
        steps += 1
        length += 1
        episode_return += r
        finished = (done & active).nonzero().flatten()
        if finished.numel():
            column = count[finished]
            rms[finished, column] = rms_error(learner.table[finished], truth, mdp.terminal)
            if greedy_ok is not None:
                greedy_ok[finished, column] = greedy_is_optimal(learner.table[finished], optimal,
                                                                mdp.terminal)
            lengths[finished, column] = length[finished]
            returns[finished, column] = episode_return[finished]
            slowest = int(count.min())
            count[finished] += 1
            if after_episode is not None and int(count.min()) > slowest:
                after_episode(int(count.min()))
        x_start = mdp.sample_start(rand[:, 0])
        u_start = learner.act(x_start, rand[:, 2:])
        x = torch.where(done, x_start, x_next)
        u = torch.where(done, u_start, u_next)
        length = torch.where(done, torch.zeros_like(length), length)
        episode_return = torch.where(done, torch.zeros_like(episode_return), episode_return)
    return EpisodeRecord(rms, greedy_ok, lengths, returns, steps)


def settled_after(flags: torch.Tensor) -> torch.Tensor:
    """Per learner, the number of episodes after which ``flags`` (``(P, episodes)`` bool, for
    example "the greedy policy is optimal") holds and stays so until the end, ``(P,)`` long;
    -1 where it does not hold after the last episode."""
    stays = flags.flip(-1).cumprod(-1).flip(-1).bool()  # holds from this episode on
    first = stays.int().argmax(-1) + 1
    return torch.where(stays[:, -1], first, torch.full_like(first, -1))
