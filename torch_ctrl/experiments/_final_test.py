"""Results measured at the end of training (docs/fvi.md#results-at-the-end-of-training): the
greedy policy's test from the plant's standard start, per learner, for every continuous-time
learner.

A learner's final test *holds* when its trial ran to the time limit (no failure, no penalty),
ended in the goal region, and spent at least ``hold_time`` s there (the plant's ``hold_time``,
else three quarters of its ``trial_time``: 15 of the pendulum's and cart-pole's 20 s). A plant
without trial rules (a Gymnasium environment) holds where its test succeeds.
"""

from __future__ import annotations

import statistics

import torch

from torch_ctrl.approximators import Approximator
from torch_ctrl.ct.value import ValueLearner
from torch_ctrl.logging import RunLogger
from torch_ctrl.trainers.ct_trainer import CTTrainer, History
from torch_ctrl.viz import fvi as viz_fvi
from torch_ctrl.viz import plant as viz

HOLD_SHARE = 0.75     # of trial_time in the goal that make a final test hold, by default


def greedy_test(plant, value: Approximator, policy, P: int, tau_v: float, dtype: torch.dtype,
                device: torch.device) -> CTTrainer:
    """One trial per learner from the plant's nominal start, learning and exploration off
    (figure 5.4), the trajectory recorded."""
    learner = ValueLearner(value, dt=plant.dt, tau_v=tau_v, kappa=tau_v, eta_v=0.0)
    env = plant.trials(P, [], dtype, device, fixed_start=True)
    test = CTTrainer(env, learner, policy, None, trials=1, learn=False, record_trajectory=True)
    test.run()
    return test


def test_steps(test: CTTrainer, learner: int, dt: float) -> int:
    """The steps of ``learner``'s test trial (it may end early, at a failure; the batch runs on
    until every learner's has ended)."""
    return max(1, round(float(test.history["duration"][learner, 0]) / dt))


def held(plant, test: CTTrainer) -> torch.Tensor:
    """``(P,)`` bool: the learners whose test holds (module docstring)."""
    h = test.history
    trial_time = getattr(plant, "trial_time", None)
    if trial_time is None or not callable(getattr(plant, "goal", None)):
        return h["success"][:, 0] == 1
    steps = [test_steps(test, i, plant.dt) for i in range(test.P)]
    last = torch.stack([test.trajectory[s - 1][0][i].cpu() for i, s in enumerate(steps)])
    full = (h["duration"][:, 0] - trial_time).abs() < plant.dt / 2
    hold = getattr(plant, "hold_time", HOLD_SHARE * trial_time)
    return full & plant.goal(last.double()).cpu() & (h[plant.goal_name][:, 0] >= hold)


def results(plant, test: CTTrainer) -> dict[str, torch.Tensor]:
    """Per learner ``(P,)``: the goal metric, the return, and whether it holds (as float)."""
    h = test.history
    return {plant.goal_name: h[plant.goal_name][:, 0], "return": h["return"][:, 0],
            "held": held(plant, test).double()}


def summary(plant, test: CTTrainer) -> dict:
    """The ``summary.json`` keys of the final test: ``final_test_<goal>``, ``final_test_return``
    and ``final_held`` per learner, ``final_held_rate``."""
    goal = plant.goal_name
    r = results(plant, test)
    hold = [bool(v) for v in r["held"].tolist()]
    return {f"final_test_{goal}": [round(v, 4) for v in r[goal].tolist()],
            "final_test_return": [round(v, 4) for v in r["return"].tolist()],
            "final_held": hold, "final_held_rate": sum(hold) / len(hold),
            "final_goal_name": goal}


def headline(summary: dict) -> str:
    """``final_held_rate 1.00 (16/16 final tests hold) | final t_up median 16.6``."""
    hold, goal = summary["final_held"], summary["final_goal_name"]
    med = statistics.median(summary[f"final_test_{goal}"])
    return (f"final_held_rate {summary['final_held_rate']:.2f} ({sum(hold)}/{len(hold)} final "
            f"tests hold) | final {goal} median {med:.2f}")


def figures(logger: RunLogger, plant, value: Approximator, test: CTTrainer, history: History,
            completed: int, learner: int = 0) -> None:
    """The value over the plant's value plane with learner ``learner``'s final test on it, the
    test's states and actions, and the held rate per iteration."""
    steps = test_steps(test, learner, plant.dt)
    states = torch.stack([x[learner] for x, _ in test.trajectory[:steps]])
    actions = torch.stack([u[learner] for _, u in test.trajectory[:steps]])
    logger.figure("figures/value_function", viz.value_function(value, learner, plant, states),
                  completed)
    logger.figure("figures/test_trial", viz.test_trial(states, plant.dt, plant), completed)
    logger.figure("figures/test_action", viz.actions(actions, plant.dt, plant.u_max), completed)
    if "held" in history.data:
        logger.figure("figures/held_rate", viz_fvi.held_rate(history["held"][:, :completed]),
                      completed)
