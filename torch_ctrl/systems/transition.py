"""What one environment step tells the trainer: how a trial ended, not only that it did.

``terminated`` is the MDP's own end (a failure with a one-off penalty: the learner bootstraps
from zero, ``delta = (R - V(x)) / dt``, then restarts); ``restarted`` says which learners start
over, separately from the end kind (a pendulum trial's time limit restarts without a terminal
update; a docking trial that succeeds at 400 s is only a record boundary: no restart, the state,
traces and noise go on). ``metrics`` are the environment's own per-trial results, named by it
(``env.metrics``), valid where ``ended`` (docs/architecture.md#how-a-trial-ends). ``info`` is
the environment's own record of the step, for the hooks and policies built with that environment
(the docking's ``systems.docking.simulator.Step``: its errors, failures, sensor measurement); the
trainer passes it on and never reads it.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import torch


class Transition(NamedTuple):
    """Result of one step of a population environment (all masks ``(P,)`` bool)."""

    reward: torch.Tensor        # (P,) reward rate of the step; the one-off penalty where terminated
    # (unused where restarted but not terminated: nothing is learned across that jump)
    ended: torch.Tensor         # a trial closed at this step: ``metrics`` are valid there
    terminated: torch.Tensor    # failure: the reward is a one-off penalty, learned then restarted
    restarted: torch.Tensor     # the learner starts over: ``env.x`` holds its new start state
    metrics: dict[str, torch.Tensor]  # the environment's trial metrics, each (P,)
    info: Any = None            # the environment's own record of the step (module docstring)
    # (P,) bool where the reward is a penalty (a failed trial's penalty rate or one-off), not
    # the plant's reward rate; None: nowhere (the learner adds its action cost elsewhere)
    penalised: torch.Tensor | None = None
