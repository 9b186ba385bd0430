"""Greedy tests of the TD learner: the test trial after training (figure 5.4) and the
evaluation during training (``eval.every``, ``eval.episodes``; Stable-Baselines3's
``EvalCallback``).

An evaluation runs ``eval.episodes`` trials per learner with learning and exploration off, as the
final test does (``episode_tests``: one from the plant's test start; several, episode ``k`` from
seed ``_final_test.EPISODE_SEED + k``, a Gymnasium plant's reset seed, an ODE plant's random
start where it has one, else its fixed start), every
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


def test_trials(trainer: CTTrainer, episodes: int = 1, record_trajectory: bool = False,
                seed: int | None = None) -> CTTrainer:
    """``episodes`` trials per learner, learning and exploration off, on ``trainer``'s learner
    and policy, from the plant's test start (``fixed_start``), or with ``seed`` from the
    plant's start for that seed, the same for every learner (a Gymnasium plant's reset seed, a
    random start where the plant has one); the visited states and actions in the test's
    ``trajectory`` with ``record_trajectory``. The learner's own state (its traces, which the
    test's restarts reset) is put back afterwards."""
    learner = trainer.learner
    saved = ({k: [t.clone() for t in v] if isinstance(v, list) else v.clone()
              for k, v in learner.state_dict().items()} if learner is not None else None)
    P, dtype, device = trainer.P, trainer.env.x.dtype, trainer.env.x.device
    env = (trainer.plant.trials(P, [], dtype, device, fixed_start=True) if seed is None else
           trainer.plant.trials(P, [torch.Generator().manual_seed(seed) for _ in range(P)],
                                dtype, device))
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


def episode_tests(trainer: CTTrainer, episodes: int) -> list[dict[str, torch.Tensor]]:
    """Each learner's trial metrics ``(P,)`` per episode of a greedy test of ``episodes``
    episodes: one from the plant's test start; several, episode ``k`` of every learner from
    seed ``_final_test.EPISODE_SEED + k`` (``_final_test.greedy_test``'s starts: the FVI
    learner's test episodes). Each episode is a test of its own with the population's ``P``
    copies (a learned model takes ``P`` batches, not ``P * episodes`` states in one)."""
    seeds = [None] if episodes == 1 else [final.EPISODE_SEED + k for k in range(episodes)]
    return [{k: v[:, 0] for k, v in test_trials(trainer, 1, seed=seed).history.data.items()}
            for seed in seeds]


def mean_test(P: int, per: list[dict[str, torch.Tensor]]) -> final.TestRun:
    """The per-episode metrics ``per`` as one ``TestRun``, each learner's metrics their means
    over its episodes (``success``: the share that succeeded), as ``greedy_test`` reports."""
    return final.TestRun(P, {name: torch.stack([m[name] for m in per], 1).mean(1)
                             for name in per[0]}, episodes=len(per))


def scores(plant, per: list[dict[str, torch.Tensor]]) -> dict[str, float]:
    """Means over learners and episodes (``episode_tests``) of the goal metric and return, the
    share of tests that hold (``_final_test.held``, an episode each) and of those that succeed
    (NaN of a diverged learner left out of the means, counted as not holding)."""
    results = [final.results(plant, final.TestRun(len(m["success"]), m)) for m in per]
    goal = plant.goal_name
    stack = lambda name: torch.stack([r[name] for r in results])   # noqa: E731  (episodes, P)
    success = torch.stack([m["success"] for m in per])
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
        result = scores(plant, episode_tests(trainer, self.episodes))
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
            self.save(self.run_dir / "best.pt")        # first: a kill between the two saves
        self.save(self.run_dir / "checkpoint.pt")      # leaves the best on disk already

    def state_dict(self) -> dict:
        return {"best": list(self.best) if self.best is not None else None,
                "count": self.count}

    def load_state_dict(self, state: dict) -> None:
        best = state["best"]
        self.best = tuple(best) if best is not None else None
        self.count = int(state["count"])
