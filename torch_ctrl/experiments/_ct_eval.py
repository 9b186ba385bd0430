"""Greedy tests of the TD learner: the test trial after training (figure 5.4) and the
evaluation during training (``eval.every``, ``eval.episodes``; Stable-Baselines3's
``EvalCallback``).

An evaluation runs ``eval.episodes`` trials per learner from the plant's test start with learning
and exploration off (the final test's trials, ``_final_test``: a Gymnasium plant's episodes after
the first start from its own resets, an ODE plant's from the same fixed start), every
``eval.every`` trials in a run bounded by ``trials`` (when every learner has finished that many)
or every ``eval.every`` environment steps in a run bounded by ``trainer.env_steps``. It leaves
the training untouched (its own trials, the learner's traces put back), logs TensorBoard's
``eval/`` (x: the trial index, or the environment steps, as ``eval.every`` counts) and a
``progress.csv`` row, and saves the run as ``best.pt`` where its score beats every earlier
evaluation's: the share of learners whose test holds (``_final_test.held``), ties broken by the
mean goal metric (``t_up``, a Gymnasium plant's return); ``checkpoint.pt`` is written after
every evaluation too (the last state, holding it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import torch

from torch_ctrl.experiments import _final_test as final
from torch_ctrl.io import ProgressCSV
from torch_ctrl.logging import RunLogger
from torch_ctrl.trainers.ct_trainer import CTTrainer


def test_trials(trainer: CTTrainer, episodes: int = 1,
                record_trajectory: bool = False) -> CTTrainer:
    """``episodes`` trials per learner from the plant's test start (``fixed_start``), learning
    and exploration off, on ``trainer``'s learner and policy (the visited states and actions
    in the test's ``trajectory`` with ``record_trajectory``); the learner's own state (its
    traces, which the test's restarts reset) is put back afterwards."""
    learner = trainer.learner
    saved = ({k: [t.clone() for t in v] if isinstance(v, list) else v.clone()
              for k, v in learner.state_dict().items()} if learner is not None else None)
    env = trainer.plant.trials(trainer.P, [], trainer.env.x.dtype, trainer.env.x.device,
                               fixed_start=True)
    test = CTTrainer(env, learner, trainer.policy, None, trials=episodes, learn=False,
                     record_trajectory=record_trajectory)
    try:
        test.run()
    finally:
        if saved is not None:
            learner.load_state_dict(saved)
        if hasattr(env, "close"):          # a Gymnasium plant's vector environment
            env.close()
    return test


def scores(plant, test: CTTrainer) -> dict[str, float]:
    """Means over learners and episodes of a test's goal metric and return, the share of tests
    that hold (``_final_test.held``) and of those that succeed (NaN of a diverged learner
    left out of the means, counted as not holding)."""
    episodes = test.trials
    per = [final.results(plant, final.TestRun(test.P, {k: v[:, e] for k, v in
                                                       test.history.data.items()}))
           for e in range(episodes)]
    goal = plant.goal_name
    stack = lambda name: torch.stack([r[name] for r in per])   # noqa: E731  (episodes, P)
    success = test.history["success"][:, :episodes]
    return {goal: float(stack(goal).nanmean()), "return": float(stack("return").nanmean()),
            "held_rate": float(stack("held").mean()),
            "success_rate": float((success == 1).double().mean())}


def fields(goal: str) -> list[str]:
    """The ``progress.csv`` columns of an evaluation's row (besides the trial row's)."""
    return [f"eval_{name}" for name in dict.fromkeys((goal, "return", "held_rate",
                                                      "success_rate"))]


class Evaluation:
    """Trainer hook (module docstring), registered as ``"eval"``: at ``"post_trial"``
    (``hook(trainer, k)``, evaluating after every ``every``-th trial) or at ``"interval"``
    (``hook(trainer)``, registered with ``every`` steps). Its state (the best score, the
    evaluations run) is in the trainer's checkpoint.

    Args:
        every: trials between evaluations (``by_steps``: environment steps, which the trainer
            counts for an interval hook).
        episodes: test trials per learner and evaluation.
        by_steps: whether ``every`` counts environment steps.
        logger, progress: where the result goes (TensorBoard ``eval/``, ``progress.csv``).
        save: writes the run's checkpoint to the path it is given: ``checkpoint.pt`` after
            every evaluation (so that the last checkpoint holds it), ``best.pt`` after the best.
        run_dir: the run directory.
    """

    def __init__(self, every: int, episodes: int, by_steps: bool, logger: RunLogger,
                 progress: ProgressCSV, save: Callable[[Path], None], run_dir: Path) -> None:
        self.every, self.episodes, self.by_steps = every, episodes, by_steps
        self.logger, self.progress, self.save = logger, progress, save
        self.run_dir = run_dir
        self.best: tuple[float, float] | None = None   # (held rate, goal mean) so far
        self.count = 0

    def __call__(self, trainer: CTTrainer, k: int | None = None) -> None:
        if k is not None and (k + 1) % self.every:
            return
        plant = trainer.plant
        result = scores(plant, test_trials(trainer, self.episodes))
        self.count += 1
        x = trainer.env_steps if self.by_steps else trainer.reported
        self.logger.scalars({f"eval/{name}": v for name, v in result.items()}, x)
        self.progress.write({"kind": "eval", "trial": trainer.reported,
                             "env_steps": trainer.env_steps, "wall_s": round(trainer.elapsed, 3),
                             **{f"eval_{name}": v for name, v in result.items()}})
        goal = result[plant.goal_name]
        score = (result["held_rate"], goal if math.isfinite(goal) else -math.inf)
        best = self.best is None or score > self.best
        if best:
            self.best = score
        self.save(self.run_dir / "checkpoint.pt")
        if best:
            self.save(self.run_dir / "best.pt")

    def state_dict(self) -> dict:
        return {"best": list(self.best) if self.best is not None else None,
                "count": self.count}

    def load_state_dict(self, state: dict) -> None:
        best = state["best"]
        self.best = tuple(best) if best is not None else None
        self.count = int(state["count"])
