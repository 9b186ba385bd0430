"""``learner=fvi``: continuous fitted value iteration on a plant's known model (the ``ct`` task's
second learner; docs/fvi.md).

The parts are built from the same groups as the TD learner's (``env``, ``approximator``,
``model``, ``policy``), so one trained value drives the same ``ValueGradientPolicy``, greedy
test, export and figures; ``learner.*`` holds the iteration's keys. Outputs in the run
directory as the TD learner's: ``summary.json`` (with the end-of-training test), TensorBoard
events in ``tb/`` (``losses/fit_loss``, ``values/target_mean``, ``eval/*`` per iteration),
figures, ``checkpoint.pt`` (every ``logger.checkpoint_every`` iterations and at the end).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import torch
from omegaconf import DictConfig, ListConfig

from torch_ctrl import interrupt
from torch_ctrl.classic import lqr
from torch_ctrl.config import (flatten, in_range, require, require_bool, require_choice,
                               require_int, require_number, require_positive,
                               require_positive_int, select, torch_dtype)
from torch_ctrl.ct.fvi import FittedValueIteration
from torch_ctrl.ct.model import KnownModel
from torch_ctrl.ct.policy import ValueGradientPolicy
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import _ct_build as build
from torch_ctrl.experiments import _plant
from torch_ctrl.experiments import _final_test as final
from torch_ctrl.experiments._legacy import checkpoint_config, comparable
from torch_ctrl.io import load_checkpoint, save_checkpoint, write_json
from torch_ctrl.logging import RunLogger
from torch_ctrl.systems.plant import rk4
from torch_ctrl.trainers.fvi_trainer import FVITrainer

RESUMABLE = ("trials", "learner.iterations", "resume", "logger.", "trainer.")
STATES = ("uniform", "rollouts")
OPTIMIZERS = {"adam": torch.optim.Adam, "sgd": torch.optim.SGD}
ROLLOUT_STARTS = 16          # greedy roll-outs per learner for learner.states=rollouts


def validate(cfg: DictConfig) -> None:
    """Every key ``learner=fvi`` reads; each failure names its key."""
    plant = _plant.build_plant(cfg)
    require(cfg, "model.kind", lambda v: v == "known",
            "known: learner=fvi plans on the plant's own model (a fitted one: issue 32)")
    design = lqr.design_model(plant)
    if not (callable(getattr(design, "f", None)) and callable(getattr(design, "reward", None))):
        raise ConfigError(f"learner=fvi plans on the plant's model: {plant_id(cfg)} has no "
                          f"f(x, u) and reward(x, u) (nor an env.design with them)")
    build.validate_approximator(cfg, "approximator", in_dim=plant.state_dim)
    if str(cfg.approximator._target_).endswith("ScatteredNRBF"):
        raise ConfigError("approximator=nrbf_som places its centres over the TD learner's "
                          "visited states: learner=fvi has no trials (use nrbf, mlp or "
                          "goal_peaked)")
    build.require_goal(cfg, plant)
    validate_learner(cfg)
    if cfg.learner.failures == "absorb" and float(getattr(design, "penalty_time", 1.0)) == 0:
        raise ConfigError("learner.failures=absorb reads env.penalty_reward as a rate kept "
                          "forever: with env.penalty_time=0 it is a one-off reward (use "
                          "learner.failures=ignore, or a penalty_time > 0)")
    if float(cfg.learner.goal_fraction) > 0 and getattr(design, "goal_state", None) is None:
        raise ConfigError(f"learner.goal_fraction={cfg.learner.goal_fraction} samples near the "
                          f"plant's goal_state: {plant_id(cfg)} has none (set it to 0)")
    require_choice(cfg, "init.kind", ("zero",))
    if select(cfg, "monitor") is not None:
        raise ConfigError("monitor=som watches the TD learner's trials: learner=fvi has none "
                          "(drop monitor)")
    build.validate_outputs(cfg)


def validate_learner(cfg: DictConfig) -> None:
    """``learner.*`` of ``learner=fvi`` and the policy keys it reads."""
    require_positive(cfg, "learner.tau_v")
    for key in ("iterations", "samples", "horizon", "epochs", "batch", "rollout_steps",
                "test_episodes"):
        require_positive_int(cfg, f"learner.{key}")
    require_choice(cfg, "learner.states", STATES)
    require_choice(cfg, "learner.failures", ("ignore", "absorb"))
    require_number(cfg, "learner.goal_fraction", ge=0, le=1)
    require_number(cfg, "learner.goal_spread", gt=0, le=1)
    rollouts = require_number(cfg, "learner.rollout_fraction", ge=0, le=1)
    if cfg.learner.states == "rollouts" and rollouts + float(cfg.learner.goal_fraction) > 1:
        raise ConfigError(f"learner.goal_fraction={cfg.learner.goal_fraction} + "
                          f"learner.rollout_fraction={cfg.learner.rollout_fraction} exceed 1")
    require_number(cfg, "learner.lam", ge=0, le=1)
    require_number(cfg, "learner.polyak", gt=0, le=1)
    require_choice(cfg, "learner.optimizer", tuple(OPTIMIZERS))
    lr = require(cfg, "learner.lr", lambda v: in_range(v, gt=0) or (
        isinstance(v, ListConfig) and len(v) > 0 and all(in_range(e, gt=0) for e in v)),
        "a finite number > 0, or a list of them (one per learner)")
    if isinstance(lr, ListConfig) and len(lr) != cfg.population:
        raise ConfigError(f"learner.lr has {len(lr)} entries but population={cfg.population}: "
                          f"give one per learner or a single number")
    require_int(cfg, "learner.test_every", ge=0)
    require_choice(cfg, "learner.on_divergence", ("freeze", "stop"))
    require_choice(cfg, "learner.kind", ("fvi",))
    require_choice(cfg, "policy.name", ("value_gradient",))
    require_choice(cfg, "policy.squash", ("atan", "clip"))
    require_positive(cfg, "policy.c")
    require_bool(cfg, "policy.action_cost")
    if select(cfg, "policy.exploration") is not None:
        raise ConfigError("policy.exploration: learner=fvi acts greedily and explores by its "
                          "state samples (learner.states): set policy.exploration=null")


def plant_id(cfg: DictConfig) -> str:
    return f"env._target_={cfg.env._target_}"


def model_step(design, dt: float) -> Callable[[torch.Tensor, torch.Tensor], torch.Tensor]:
    """The state after ``dt`` under a constant action: the plant's own ``integrate`` where it
    has one and its step is ``dt``, else one Runge-Kutta 4 step of its ``f``."""
    own = getattr(design, "dt", None)
    if callable(getattr(design, "integrate", None)) and own is not None and abs(own - dt) < 1e-12:
        return design.integrate
    return lambda x, u: rk4(design.f, x, u, dt)


class StateSampler:
    """``iteration -> (P, N, n)``: learner ``i``'s states from its own generator: uniform over
    the region, a ``goal_fraction`` uniform in a box of ``goal_spread`` of the region's
    half-range around the goal, and with ``states=rollouts`` a ``rollout_fraction`` picked from
    greedy roll-outs of the model (``ROLLOUT_STARTS`` per learner, from the plant's nominal start
    where it has one and uniform states, ``rollout_steps`` each)."""

    def __init__(self, cfg: DictConfig, plant, objective: FittedValueIteration, value,
                 gens: list[torch.Generator], dtype: torch.dtype, device: torch.device) -> None:
        ln = cfg.learner
        self.objective, self.value, self.gens = objective, value, gens
        self.dtype, self.device = dtype, device
        self.low = torch.tensor(list(plant.state_low), dtype=torch.float64)
        self.high = torch.tensor(list(plant.state_high), dtype=torch.float64)
        goal = getattr(lqr.design_model(plant), "goal_state", None)   # goal_fraction > 0 only
        self.goal = None if goal is None else torch.tensor(list(goal), dtype=torch.float64)
        start = getattr(plant, "initial_state", None)     # a Gymnasium plant has none
        self.start = (torch.as_tensor(start(None), dtype=torch.float64)[None]
                      if callable(start) else torch.empty(0, len(self.low), dtype=torch.float64))
        N = int(ln.samples)
        self.n_goal = round(float(ln.goal_fraction) * N)
        self.n_roll = round(float(ln.rollout_fraction) * N) if ln.states == "rollouts" else 0
        self.n_uniform = N - self.n_goal - self.n_roll
        self.spread = float(ln.goal_spread) * (self.high - self.low) / 2
        if self.n_goal and self.goal is None:
            raise ValueError("goal_fraction > 0 needs the plant's goal_state")
        self.rollout_steps = int(ln.rollout_steps)

    def _box(self, g: torch.Generator, n: int, low: torch.Tensor,
             high: torch.Tensor) -> torch.Tensor:
        return low + (high - low) * torch.rand(n, len(low), generator=g, dtype=torch.float64)

    def __call__(self, iteration: int) -> torch.Tensor:
        boxes = [(self.n_uniform, self.low, self.high)]
        if self.n_goal:
            boxes.append((self.n_goal, self.goal - self.spread, self.goal + self.spread))
        parts = [torch.stack([torch.cat([self._box(g, *box) for box in boxes])
                              for g in self.gens]).to(self.dtype).to(self.device)]
        if self.n_roll:
            starts = torch.stack([torch.cat([self.start, self._box(
                g, ROLLOUT_STARTS - len(self.start), self.low, self.high)]) for g in self.gens])
            visited = self.objective.rollout(self.value, starts.to(self.dtype).to(self.device),
                                             self.rollout_steps)
            pick = torch.stack([torch.randint(visited.shape[1], (self.n_roll,), generator=g)
                                for g in self.gens]).to(self.device)
            parts.append(visited.gather(1, pick[..., None].expand(-1, -1, visited.shape[2])))
        return torch.cat(parts, 1)


class GreedyTest:
    """The trainer's ``test``: the greedy test of every learner (``_final_test.greedy_test``),
    the latest kept with the number of iterations it followed, for the run's final test."""

    def __init__(self, plant, policy: ValueGradientPolicy, episodes: int, dtype: torch.dtype,
                 device: torch.device) -> None:
        self.plant, self.policy, self.episodes = plant, policy, episodes
        self.dtype, self.device = dtype, device
        self.latest: tuple[int, final.TestRun] | None = None

    def __call__(self, trainer: FVITrainer) -> dict[str, torch.Tensor]:
        run = final.greedy_test(self.plant, trainer.value, self.policy, trainer.P, self.dtype,
                                self.device, self.episodes)
        self.latest = (trainer.completed, run)
        return final.results(self.plant, run)


def build_run(cfg: DictConfig) -> tuple[FVITrainer, list[torch.Generator], ValueGradientPolicy]:
    """Every object of an FVI run, wired into its trainer (nothing runs yet)."""
    dtype, device = torch_dtype(cfg), torch.device(cfg.device)
    P, ln = cfg.population, cfg.learner
    plant = _plant.build_plant(cfg)
    design = lqr.design_model(plant)
    gens = build.generators(cfg.seed, P)
    rho = build.reward_rate(cfg, design, plant.u_max)
    value = build.build_approximator(cfg.approximator, P, plant.state_low, plant.state_high,
                                     plant.periodic, 1, gens, dtype, device,
                                     goal=build.goal_of(cfg, plant))
    policy = ValueGradientPolicy(KnownModel(design), u_max=plant.u_max, c=cfg.policy.c,
                                 squash=cfg.policy.squash)
    failed = getattr(design, "failed", None) if ln.failures == "absorb" else None
    objective = FittedValueIteration(
        policy, model_step(design, plant.dt), rho, plant.dt, float(ln.tau_v), int(ln.horizon),
        float(ln.lam), failed=failed if callable(failed) else None,
        penalty=float(getattr(design, "penalty_reward", 0.0)))
    per_learner = isinstance(ln.lr, ListConfig)     # a learning rate per learner: fit's scale
    optimizer = OPTIMIZERS[ln.optimizer](value.parameters(),
                                         lr=1.0 if per_learner else float(ln.lr))
    step_scale = (torch.tensor([float(v) for v in ln.lr], dtype=dtype, device=device)
                  if per_learner else None)
    sampler = StateSampler(cfg, plant, objective, value, gens, dtype, device)

    trainer = FVITrainer(objective, value, optimizer, sampler, gens, int(ln.iterations),
                         int(ln.epochs), int(ln.batch), polyak=float(ln.polyak),
                         test=GreedyTest(plant, policy, int(ln.test_episodes), dtype, device),
                         test_every=int(ln.test_every), on_divergence=ln.on_divergence,
                         plant=plant, step_scale=step_scale)
    return trainer, gens, policy


def _save(path: Path, trainer: FVITrainer, gens: list[torch.Generator], cfg: DictConfig) -> None:
    save_checkpoint(path, {"trainer": trainer.state_dict(),
                           "generators": [g.get_state() for g in gens]},
                    checkpoint_config(cfg, RESUMABLE))


class IterationReporter:
    """``post_iteration`` hook: TensorBoard scalars, a progress line, checkpoints."""

    def __init__(self, cfg: DictConfig, logger: RunLogger, run_dir: Path, goal: str,
                 gens: list[torch.Generator]) -> None:
        self.cfg, self.logger, self.run_dir, self.goal, self.gens = cfg, logger, run_dir, goal, \
            gens

    def __call__(self, trainer: FVITrainer, k: int) -> None:
        h, step = trainer.history, k + 1
        scalars = {"losses/fit_loss": h["fit_loss"][:, k].nanmean().item(),
                   "values/target_mean": h["target_mean"][:, k].nanmean().item(),
                   "perf/train_s": trainer.train_s}
        tested = "held" in h.data and not bool(h["held"][:, k].isnan().all())
        if tested:
            scalars.update({"eval/held_rate": h["held"][:, k].mean().item(),
                            f"eval/test_{self.goal}": h[self.goal][:, k].mean().item(),
                            "eval/test_return": h["return"][:, k].mean().item()})
        self.logger.scalars(scalars, step)
        every = self.cfg.logger.progress_every
        if every and (step % every == 0 or step == trainer.iterations):
            test = (f" | test: held {h['held'][:, k].mean():.2f}, {self.goal} "
                    f"{h[self.goal][:, k].mean():5.2f}" if tested else "")
            print(f"iteration {step:4d}/{trainer.iterations} | fit loss "
                  f"{h['fit_loss'][:, k].nanmean():.2e} | target mean "
                  f"{h['target_mean'][:, k].nanmean():.3f}{test} | {trainer.train_s:.1f} s",
                  flush=True)
        ck = self.cfg.logger.checkpoint_every
        if ck and step % ck == 0:
            _save(self.run_dir / "checkpoint.pt", trainer, self.gens, self.cfg)


def run(cfg: DictConfig, run_dir: Path) -> dict:
    logger = RunLogger(run_dir, tensorboard=cfg.logger.tensorboard, save_png=cfg.logger.figures)
    trainer, gens, policy = build_run(cfg)
    plant = trainer.plant
    goal = plant.goal_name
    trainer.register("post_iteration", IterationReporter(cfg, logger, run_dir, goal, gens),
                     name="reporter")
    if cfg.get("resume"):
        state = load_checkpoint(Path(cfg.resume), checkpoint_config(cfg, RESUMABLE),
                                normalise=comparable, resumable=RESUMABLE)["state"]
        trainer.load_state_dict(state["trainer"])
        for g, s in zip(gens, state["generators"]):
            g.set_state(s)
        if trainer.completed > int(cfg.learner.iterations):
            raise ConfigError(f"learner.iterations={cfg.learner.iterations}: the checkpoint "
                              f"{cfg.resume} has run {trainer.completed} already (a resume "
                              f"continues a run; give at least {trainer.completed})")
        print(f"resumed from {cfg.resume} at iteration {trainer.completed}", flush=True)
    P = cfg.population
    print(f"{str(cfg.env._target_).rsplit('.', 1)[-1]}: population {P}, "
          f"{cfg.learner.iterations} iterations of fitted value iteration, "
          f"{type(trainer.value).__name__} value, {cfg.learner.samples} states each",
          flush=True)
    _save(run_dir / "checkpoint.pt", trainer, gens, cfg)
    try:
        with interrupt.stopping(trainer) as stop:
            trainer.run()
    finally:
        logger.flush()
    _save(run_dir / "checkpoint.pt", trainer, gens, cfg)
    latest = trainer.test.latest                   # the last iteration's test, where it ran
    if latest is not None and latest[0] == trainer.completed:
        test = latest[1]
    else:
        test = final.greedy_test(plant, trainer.value, policy, P, torch_dtype(cfg),
                                 torch.device(cfg.device), int(cfg.learner.test_episodes))
    summary = {"task": "ct", "learner": "fvi", "plant": str(cfg.env._target_),
               "population": P, "iterations": cfg.learner.iterations,
               "iterations_run": trainer.completed,
               **final.summary(plant, test),
               "held_per_iteration": [None if torch.isnan(v) else round(float(v), 4)
                                      for v in trainer.history["held"].mean(0)[
                                          :trainer.completed]]
               if "held" in trainer.history.data else [],
               "train_s": trainer.train_s, "test_s": trainer.test_s, "wall_s": trainer.wall_s,
               "status": ("interrupted" if stop.signal else "diverged" if trainer.diverged
                          else "ok"),
               "diverged": trainer.diverged}
    if stop.signal:
        summary["interrupted_by"] = stop.signal
    summary["objective"] = summary["final_held_rate"]
    summary["objective_direction"] = "maximize"
    write_json(run_dir / "summary.json", summary)
    if cfg.logger.figures:
        final.figures(logger, plant, trainer.value, test, trainer.history, trainer.completed)
    logger.hparams(flatten(cfg), {"final_held_rate": summary["final_held_rate"]})
    logger.close()
    print(result_line(summary), flush=True)
    return summary


def result_line(summary: dict) -> str:
    """The run's last line: the end-of-training test first, then the time."""
    interrupted = (f" (interrupted after {summary['iterations_run']}/{summary['iterations']} "
                   f"iterations)" if summary["status"] == "interrupted" else "")
    return (f"{final.headline(summary)} | {summary['train_s']:.1f} s training, "
            f"{summary['test_s']:.1f} s tests{interrupted}")
