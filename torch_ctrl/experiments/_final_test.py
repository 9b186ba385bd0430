"""Results measured at the end of training (docs/fvi.md#results-at-the-end-of-training): the
greedy policy's test from the plant's standard start, per learner, for every continuous-time
learner.

A learner's final test *holds* when its trial ran to the time limit (no failure, no penalty),
ended in the goal region, and spent at least ``hold_time`` s there (the plant's ``hold_time``,
else three quarters of its ``trial_time``: 15 of the pendulum's and cart-pole's 20 s). A plant
without these trial metrics (``failed``, ``goal_at_end``: ``ODETrials``'; a Gymnasium
environment's) holds where its test succeeds: with several test episodes, where their mean goal
metric reaches the plant's success threshold (``success_time``: a Gymnasium plant's
``success_return``), the field's test of a mean return.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field

import torch

from torch_ctrl.approximators import Approximator
from torch_ctrl.ct.fvi import value_and_gradient
from torch_ctrl.logging import RunLogger
from torch_ctrl.trainers.ct_trainer import CTTrainer, History
from torch_ctrl.viz import fvi as viz_fvi
from torch_ctrl.viz import plant as viz

HOLD_SHARE = 0.75     # of trial_time in the goal that make a final test hold, by default
EPISODE_SEED = 2_000_000   # episode k of a several-episode test starts from seed EPISODE_SEED + k


@dataclass
class TestRun:
    """One greedy trial per learner: each learner's trial metrics ``(P,)`` (the plant trials'
    ``metrics``) and the states and actions of every step ``(P, n)``, ``(P, m)`` (a learner
    whose trial ended early repeats nothing: read its own ``test_steps``)."""

    P: int
    metrics: dict[str, torch.Tensor]
    states: list[torch.Tensor] = field(default_factory=list)
    actions: list[torch.Tensor] = field(default_factory=list)
    episodes: int = 1           # per learner; the metrics are the means over them

    @classmethod
    def of(cls, test: CTTrainer) -> TestRun:
        """The test trial a ``CTTrainer`` ran (the TD learner's, ``ct.run_test_trial``)."""
        return cls(test.P, {k: v[:, 0] for k, v in test.history.data.items()},
                   [x for x, _ in test.trajectory], [u for _, u in test.trajectory])


def greedy_test(plant, value: Approximator, policy, P: int, dtype: torch.dtype,
                device: torch.device, episodes: int = 1) -> TestRun:
    """``episodes`` trials per learner, greedy (eq. 3.20 on ``value``'s gradient, no
    exploration, no learning; figure 5.4). One episode starts from the plant's nominal start;
    several start each from its own seed, ``EPISODE_SEED + k`` for episode ``k`` of every
    learner (a Gymnasium environment's reset seed, a random start where the plant has one), and
    each learner's metrics are the means over its episodes (``success``: the share that
    succeeded). The states and actions kept are those of each learner's first episode."""
    E = episodes
    if E == 1:
        env = plant.trials(P, [], dtype, device, fixed_start=True)
    else:
        env = plant.trials(P * E, [torch.Generator().manual_seed(EPISODE_SEED + k)
                                   for _ in range(P) for k in range(E)], dtype, device)
    ended = torch.zeros(P * E, dtype=torch.bool, device=device)
    metrics = {name: torch.full((P * E,), float("nan"), dtype=torch.float64)
               for name in env.metrics}
    run = TestRun(P, metrics, episodes=E)
    try:
        while not bool(ended.all()):
            x = env.x
            _, g = value_and_gradient(value, x.view(P, E, -1))
            u = policy.act(x, g.reshape(P * E, -1)).detach()
            run.states.append(x[::E])
            run.actions.append(u[::E])
            tr = env.step(u, ~ended)
            new = (tr.ended & ~ended).cpu()
            for name in env.metrics:
                metrics[name] = torch.where(new, tr.metrics[name].detach().cpu().double(),
                                            metrics[name])
            ended = ended | tr.ended
    finally:
        if hasattr(env, "close"):             # a Gymnasium plant's vector environment
            env.close()
    run.metrics = {name: v.view(P, E).mean(1) for name, v in metrics.items()}
    return run


def test_steps(test: TestRun, learner: int, dt: float) -> int:
    """The steps of ``learner``'s test trial (it may end early, at a failure; the batch runs on
    until every learner's has ended)."""
    return max(1, round(float(test.metrics["duration"][learner]) / dt))


def held(plant, test: TestRun) -> torch.Tensor:
    """``(P,)`` bool: the learners whose test holds (module docstring)."""
    m = test.metrics
    trial_time = getattr(plant, "trial_time", None)
    if trial_time is None or not {"failed", "goal_at_end"} <= set(m):
        if test.episodes > 1:                  # the mean of the episodes against the threshold
            return m[plant.goal_name] >= plant.success_time
        return m["success"] == 1
    full = (m["duration"] - trial_time).abs() < plant.dt / 2
    hold = getattr(plant, "hold_time", HOLD_SHARE * trial_time)
    return full & (m["failed"] == 0) & (m["goal_at_end"] == 1) & (m[plant.goal_name] >= hold)


def results(plant, test: TestRun) -> dict[str, torch.Tensor]:
    """Per learner ``(P,)``: the goal metric, the return, and whether it holds (as float)."""
    m = test.metrics
    return {plant.goal_name: m[plant.goal_name], "return": m["return"],
            "held": held(plant, test).double()}


def summary(plant, test: TestRun) -> dict:
    """The ``summary.json`` keys of the final test: ``final_test_<goal>``, ``final_test_return``
    and ``final_held`` per learner, ``final_held_rate``."""
    goal = plant.goal_name
    r = results(plant, test)
    hold = [bool(v) for v in r["held"].tolist()]
    return {f"final_test_{goal}": _json(r[goal]), "final_test_return": _json(r["return"]),
            "final_held": hold, "final_held_rate": sum(hold) / len(hold),
            "final_goal_name": goal}


def _json(values: torch.Tensor) -> list[float | None]:
    """Rounded, ``None`` where not finite (a diverged learner's test: JSON has no NaN)."""
    return [round(v, 4) if math.isfinite(v) else None for v in values.tolist()]


def headline(summary: dict) -> str:
    """``final_held_rate 1.00 (16/16 final tests hold) | final t_up median 16.6``; a return (a
    Gymnasium plant's goal) by its mean over the learners, as the field reports it."""
    hold, goal = summary["final_held"], summary["final_goal_name"]
    finite = [v for v in summary[f"final_test_{goal}"] if v is not None]
    held = (f"final_held_rate {summary['final_held_rate']:.2f} ({sum(hold)}/{len(hold)} final "
            f"tests hold)")
    if not finite:
        return f"{held} | final {goal}: none finite"
    if goal == "return":
        episodes = summary.get("final_test_episodes", 1)
        each = f" x {episodes} episodes" if episodes > 1 else ""
        return (f"{held} | final mean return {statistics.fmean(finite):.1f} over "
                f"{len(finite)} learners{each}")
    return f"{held} | final {goal} median {statistics.median(finite):.2f}"


def figures(logger: RunLogger, plant, value: Approximator, test: TestRun, history: History,
            completed: int, learner: int = 0) -> None:
    """The value over the plant's value plane with learner ``learner``'s final test on it, the
    test's states and actions, and the held rate per iteration."""
    steps = test_steps(test, learner, plant.dt)
    states = torch.stack([x[learner] for x in test.states[:steps]])
    actions = torch.stack([u[learner] for u in test.actions[:steps]])
    logger.figure("figures/value_function", viz.value_function(value, learner, plant, states),
                  completed)
    logger.figure("figures/test_trial", viz.test_trial(states, plant.dt, plant, learner),
                  completed)
    logger.figure("figures/test_action", viz.actions(actions, plant.dt, plant.u_max,
                                                     viz.action_label(plant), learner), completed)
    if "held" in history.data:
        logger.figure("figures/held_rate", viz_fvi.held_rate(history["held"][:, :completed]),
                      completed)
