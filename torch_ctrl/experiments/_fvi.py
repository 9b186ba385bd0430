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
from typing import NamedTuple

import torch
from omegaconf import DictConfig, ListConfig

from torch_ctrl import interrupt
from torch_ctrl.classic import lqr
from torch_ctrl.config import (flatten, in_range, require, require_bool, require_choice,
                               require_int, require_number, require_positive,
                               require_positive_int, select, torch_dtype)
from torch_ctrl.ct.fitted_model import INTEGRATORS, FittedModel, FittedReward
from torch_ctrl.ct.fvi import FittedValueIteration
from torch_ctrl.ct.model import KnownModel
from torch_ctrl.ct.replay import ReplayBuffer
from torch_ctrl.ct.policy import ValueGradientPolicy
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import _ct_build as build
from torch_ctrl.experiments import _plant
from torch_ctrl.experiments import _final_test as final
from torch_ctrl.experiments._legacy import checkpoint_config, comparable
from torch_ctrl.io import ProgressCSV, load_checkpoint, save_checkpoint, write_json
from torch_ctrl.logging import RunLogger
from torch_ctrl.systems.plant import rk4
from torch_ctrl.trainers.experience import Experience
from torch_ctrl.trainers.fvi_trainer import FVITrainer

RESUMABLE = ("trials", "learner.iterations", "resume", "logger.", "trainer.")
STATES = ("uniform", "rollouts")
MODELS = ("known", "fitted")
OPTIMIZERS = {"adam": torch.optim.Adam, "sgd": torch.optim.SGD}
ROLLOUT_STARTS = 16          # greedy roll-outs per learner for learner.states=rollouts


def validate(cfg: DictConfig) -> None:
    """Every key ``learner=fvi`` reads; each failure names its key."""
    plant = _plant.build_plant(cfg)
    kind = require(cfg, "model.kind", lambda v: v in MODELS,
                   "known (the plant's own f) or fitted (learned from its transitions): "
                   "learner=fvi's models (the online ones are learner=ct_td's)")
    design = lqr.design_model(plant)
    if kind == "known" and not (callable(getattr(design, "f", None))
                                and callable(getattr(design, "reward", None))):
        raise ConfigError(f"learner=fvi model=known plans on the plant's model: "
                          f"{plant_id(cfg)} has no f(x, u) and reward(x, u) (nor an env.design "
                          f"with them): model=fitted learns one from its transitions")
    if kind == "fitted":
        validate_fitted(cfg, plant, design)
    build.validate_approximator(cfg, "approximator", in_dim=plant.state_dim)
    if str(cfg.approximator._target_).endswith("ScatteredNRBF"):
        raise ConfigError("approximator=nrbf_som places its centres over the TD learner's "
                          "visited states: learner=fvi has no trials (use nrbf, mlp or "
                          "goal_peaked)")
    build.require_goal(cfg, plant)
    validate_learner(cfg)
    if cfg.learner.failures == "absorb" and not callable(getattr(design, "failed", None)):
        raise ConfigError(f"learner.failures=absorb ends roll-outs where the plant says a state "
                          f"failed: {plant_id(cfg)} has no failed(x) (use learner.failures="
                          f"ignore)")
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


def act_steps(cfg: DictConfig, plant) -> int | None:
    """``model.act_steps``, else one trial's length: an ODE plant's longest trial (with its
    penalty phase), a Gymnasium id's time limit; ``None`` where the plant has neither."""
    given = select(cfg, "model.act_steps")
    if given is not None:
        return int(given)
    return getattr(plant, "longest_trial_steps", None) or getattr(plant, "episode_steps", None)


def validate_fitted(cfg: DictConfig, plant, design) -> None:
    """``model=fitted``'s keys (the model, its fit, the acting)."""
    for key in ("members", "fit_steps", "batch", "capacity"):
        require_positive_int(cfg, f"model.{key}")
    require_int(cfg, "model.holdout", ge=2)
    require(cfg, "model.hidden", lambda v: isinstance(v, ListConfig) and len(v) > 0 and all(
        isinstance(h, int) and h > 0 for h in v), "a list of positive layer widths")
    require_choice(cfg, "model.integrator", INTEGRATORS)
    require_positive(cfg, "model.lr")
    require_number(cfg, "model.uncertainty_penalty", ge=0)
    if require_choice(cfg, "model.reward", ("auto", "known", "fitted")) == "known" and not \
            callable(getattr(design, "reward", None)):
        raise ConfigError(f"model.reward=known: {plant_id(cfg)} has no reward(x, u) (nor an "
                          f"env.design with one): use model.reward=fitted or auto")
    require_positive_int(cfg, "model.act_every")
    if select(cfg, "model.act_steps") is not None:
        require_positive_int(cfg, "model.act_steps")
    elif act_steps(cfg, plant) is None:
        raise ConfigError(f"model.act_steps=null takes one trial's length, and {plant_id(cfg)} "
                          f"has none (no trial_time, no time limit): give model.act_steps")
    require_number(cfg, "model.act_noise", ge=0)
    rollouts = require_choice(cfg, "learner.states", STATES) == "rollouts"
    shares = (require_number(cfg, "model.buffer_fraction", ge=0, le=1)
              + require_number(cfg, "learner.goal_fraction", ge=0, le=1)
              + (require_number(cfg, "learner.rollout_fraction", ge=0, le=1) if rollouts
                 else 0.0))
    if shares > 1:
        raise ConfigError(f"model.buffer_fraction={cfg.model.buffer_fraction} with the "
                          f"goal and roll-out shares exceeds 1 of learner.samples")
    if select(cfg, "trainer.env_steps") is not None:
        least = 2 * int(cfg.model.holdout)
        require_int(cfg, "trainer.env_steps", ge=least,
                    what=f"at least 2 x model.holdout = {least} transitions: the model's fit "
                         f"and its held-out share")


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


def plant_name(cfg: DictConfig, plant) -> str:
    """A Gymnasium plant's id, else the plant's class."""
    return str(getattr(plant, "id", None) or str(cfg.env._target_).rsplit(".", 1)[-1])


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
    where it has one and uniform states, ``rollout_steps`` each), and with a fitted model a
    ``model.buffer_fraction`` of the learner's visited states from its replay buffer."""

    def __init__(self, cfg: DictConfig, plant, objective: FittedValueIteration, value,
                 gens: list[torch.Generator], dtype: torch.dtype, device: torch.device,
                 buffer: ReplayBuffer | None = None) -> None:
        ln = cfg.learner
        self.buffer = buffer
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
        self.n_buffer = (round(float(cfg.model.buffer_fraction) * N) if buffer is not None
                         else 0)
        self.n_uniform = N - self.n_goal - self.n_roll - self.n_buffer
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
        if self.n_buffer:
            parts.append(self.buffer.states(self.gens, self.n_buffer).to(self.dtype))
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


class Dynamics(NamedTuple):
    """What a run plans on: the policy (with its model gain), the model's step, the reward rate
    of the target, and the data step of a fitted model (``None`` for a known one)."""

    policy: ValueGradientPolicy
    step: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
    rate: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]
    experience: Experience | None


def known_dynamics(cfg: DictConfig, plant) -> Dynamics:
    """``model=known``: the plant's own ``f`` and ``reward`` (or its ``env.design``'s)."""
    design = lqr.design_model(plant)
    policy = ValueGradientPolicy(KnownModel(design), u_max=plant.u_max, c=cfg.policy.c,
                                 squash=cfg.policy.squash)
    return Dynamics(policy, model_step(design, plant.dt),
                    build.reward_rate(cfg, design, plant.u_max), None)


def fitted_dynamics(cfg: DictConfig, plant, gens: list[torch.Generator], dtype: torch.dtype,
                    device: torch.device) -> Dynamics:
    """``model=fitted``: an ensemble fitted to the learners' own transitions (``ct.fitted_model``),
    a reward fitted too where the plant gives none (``model.reward``), the target's rate less
    ``model.uncertainty_penalty`` times the ensemble's disagreement in units of the reward
    rates' RMS (``FittedModel.doubt``)."""
    mc, P = cfg.model, cfg.population
    design = lqr.design_model(plant)
    args = (plant.state_low, plant.state_high, plant.periodic)
    model = FittedModel(P, int(mc.members), *args, plant.action_dim, plant.u_max, plant.dt,
                        list(mc.hidden), mc.integrator, gens, dtype, device)
    fitted_reward = mc.reward == "fitted" or (mc.reward == "auto" and not callable(
        getattr(design, "reward", None)))
    reward = (FittedReward(P, *args, plant.action_dim, plant.u_max, list(mc.hidden), gens,
                           dtype, device) if fitted_reward else None)
    policy = ValueGradientPolicy(model, u_max=plant.u_max, c=cfg.policy.c,
                                 squash=cfg.policy.squash)
    base = build.reward_rate(cfg, reward if fitted_reward else design, plant.u_max)
    beta = float(mc.uncertainty_penalty)
    rate = base if beta == 0 else (lambda x, u: base(x, u) - beta * model.doubt(x, u))
    buffer = ReplayBuffer(P, int(mc.capacity), plant.state_dim, plant.action_dim, dtype, device,
                          holdout=int(mc.holdout))
    optimizers = [torch.optim.Adam(net.parameters(), lr=float(mc.lr))
                  for net in (model, reward) if net is not None]
    budget = select(cfg, "trainer.env_steps")
    experience = Experience(plant, policy, model, reward, buffer, optimizers, gens,
                            int(mc.act_every), act_steps(cfg, plant), float(mc.act_noise),
                            int(mc.fit_steps), int(mc.batch),
                            None if budget is None else int(budget), dtype, device)
    return Dynamics(policy, model.step, rate, experience)


def build_run(cfg: DictConfig) -> tuple[FVITrainer, list[torch.Generator], ValueGradientPolicy]:
    """Every object of an FVI run, wired into its trainer (nothing runs yet)."""
    dtype, device = torch_dtype(cfg), torch.device(cfg.device)
    P, ln = cfg.population, cfg.learner
    plant = _plant.build_plant(cfg)
    design = lqr.design_model(plant)
    gens = build.generators(cfg.seed, P)
    value = build.build_approximator(cfg.approximator, P, plant.state_low, plant.state_high,
                                     plant.periodic, 1, gens, dtype, device,
                                     goal=build.goal_of(cfg, plant))
    dyn = (fitted_dynamics(cfg, plant, gens, dtype, device) if cfg.model.kind == "fitted"
           else known_dynamics(cfg, plant))
    failed = getattr(design, "failed", None) if ln.failures == "absorb" else None
    objective = FittedValueIteration(
        dyn.policy, dyn.step, dyn.rate, plant.dt, float(ln.tau_v), int(ln.horizon),
        float(ln.lam), failed=failed if callable(failed) else None,
        penalty=float(getattr(design, "penalty_reward", 0.0)))
    per_learner = isinstance(ln.lr, ListConfig)     # a learning rate per learner: fit's scale
    optimizer = OPTIMIZERS[ln.optimizer](value.parameters(),
                                         lr=1.0 if per_learner else float(ln.lr))
    step_scale = (torch.tensor([float(v) for v in ln.lr], dtype=dtype, device=device)
                  if per_learner else None)
    buffer = None if dyn.experience is None else dyn.experience.buffer
    sampler = StateSampler(cfg, plant, objective, value, gens, dtype, device, buffer)

    trainer = FVITrainer(objective, value, optimizer, sampler, gens, int(ln.iterations),
                         int(ln.epochs), int(ln.batch), polyak=float(ln.polyak),
                         test=GreedyTest(plant, dyn.policy, int(ln.test_episodes), dtype,
                                         device),
                         test_every=int(ln.test_every), on_divergence=ln.on_divergence,
                         plant=plant, step_scale=step_scale, experience=dyn.experience)
    return trainer, gens, dyn.policy


def _save(path: Path, trainer: FVITrainer, gens: list[torch.Generator], cfg: DictConfig) -> None:
    save_checkpoint(path, {"trainer": trainer.state_dict(),
                           "generators": [g.get_state() for g in gens]},
                    checkpoint_config(cfg, RESUMABLE))


def progress_fields(goal: str) -> list[str]:
    """``progress.csv``'s columns, one row per iteration (empty where nothing was measured)."""
    return ["iteration", "env_steps", "train_s", "fit_loss", "target_mean", "model_error",
            "explore_return", "held_rate", f"test_{goal}", "test_return"]


class IterationReporter:
    """``post_iteration`` hook: TensorBoard scalars, a progress line, a ``progress.csv`` row
    (means over the learners), checkpoints."""

    def __init__(self, cfg: DictConfig, logger: RunLogger, run_dir: Path, goal: str,
                 gens: list[torch.Generator], progress: ProgressCSV) -> None:
        self.cfg, self.logger, self.run_dir, self.goal, self.gens = cfg, logger, run_dir, goal, \
            gens
        self.progress = progress

    def __call__(self, trainer: FVITrainer, k: int) -> None:
        h, step = trainer.history, k + 1
        scalars = {"losses/fit_loss": h["fit_loss"][:, k].nanmean().item(),
                   "values/target_mean": h["target_mean"][:, k].nanmean().item(),
                   "perf/train_s": trainer.train_s}
        exp = trainer.experience
        if exp is not None:
            scalars["charts/env_steps"] = exp.env_steps
            if "model_error" in h.data and not bool(h["model_error"][:, k].isnan().all()):
                scalars["model/held_out_error"] = h["model_error"][:, k].nanmean().item()
                scalars["model/explore_return"] = h["explore_return"][:, k].nanmean().item()
                if "reward_error" in h.data:
                    scalars["model/reward_error"] = h["reward_error"][:, k].nanmean().item()
        tested = "held" in h.data and not bool(h["held"][:, k].isnan().all())
        if tested:
            scalars.update({"eval/held_rate": h["held"][:, k].mean().item(),
                            f"eval/test_{self.goal}": h[self.goal][:, k].mean().item(),
                            "eval/test_return": h["return"][:, k].mean().item()})
        self.logger.scalars(scalars, step)
        self.progress.write({
            "iteration": step, "env_steps": 0 if exp is None else exp.env_steps,
            "train_s": round(trainer.train_s, 3), "fit_loss": scalars["losses/fit_loss"],
            "target_mean": scalars["values/target_mean"],
            "model_error": scalars.get("model/held_out_error"),
            "explore_return": scalars.get("model/explore_return"),
            "held_rate": scalars.get("eval/held_rate"),
            f"test_{self.goal}": scalars.get(f"eval/test_{self.goal}"),
            "test_return": scalars.get("eval/test_return")})
        if tested and exp is not None:       # the learning curve against environment steps
            self.logger.scalars({f"env_steps/test_{self.goal}": scalars[f"eval/test_{self.goal}"],
                                 "env_steps/test_return": scalars["eval/test_return"],
                                 "env_steps/held_rate": scalars["eval/held_rate"]},
                                exp.env_steps)
        every = self.cfg.logger.progress_every
        if every and (step % every == 0 or step == trainer.iterations):
            test = (f" | test: held {h['held'][:, k].mean():.2f}, {self.goal} "
                    f"{h[self.goal][:, k].mean():5.2f}" if tested else "")
            errors = ([e for e in last_finite(h["model_error"][:, :k + 1]) if e is not None]
                      if exp is not None and "model_error" in h.data else [])
            data = (f" | {exp.env_steps:,} env steps, model error "
                    f"{sum(errors) / len(errors):.2e}" if errors else "")
            print(f"iteration {step:4d}/{trainer.iterations} | value fit loss "
                  f"{h['fit_loss'][:, k].nanmean():.2e} | target mean "
                  f"{h['target_mean'][:, k].nanmean():.3f}{test}{data} | "
                  f"{trainer.train_s:.1f} s", flush=True)
        ck = self.cfg.logger.checkpoint_every
        if ck and step % ck == 0:
            _save(self.run_dir / "checkpoint.pt", trainer, self.gens, self.cfg)


def run(cfg: DictConfig, run_dir: Path) -> dict:
    logger = RunLogger(run_dir, tensorboard=cfg.logger.tensorboard, save_png=cfg.logger.figures)
    trainer, gens, policy = build_run(cfg)
    plant = trainer.plant
    goal = plant.goal_name
    progress = ProgressCSV(run_dir / "progress.csv", progress_fields(goal))
    trainer.register("post_iteration", IterationReporter(cfg, logger, run_dir, goal, gens,
                                                         progress), name="reporter")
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
        progress.rewind({"iteration": trainer.completed})    # rows past the checkpoint
        print(f"resumed from {cfg.resume} at iteration {trainer.completed}", flush=True)
    P = cfg.population
    exp = trainer.experience
    model = ("the plant's model" if exp is None else
             f"a model fitted to its own steps ({exp.steps} each time, "
             f"{'no budget' if exp.budget is None else f'{exp.budget:,} at most'})")
    print(f"{plant_name(cfg, plant)}: population {P}, {cfg.learner.iterations} iterations of "
          f"fitted value iteration on {model}, {type(trainer.value).__name__} value, "
          f"{cfg.learner.samples} states each", flush=True)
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
               **final.summary(plant, test), "final_test_episodes": test.episodes,
               "held_per_iteration": [None if torch.isnan(v) else round(float(v), 4)
                                      for v in trainer.history["held"].mean(0)[
                                          :trainer.completed]]
               if "held" in trainer.history.data else [],
               **fitted_summary(trainer),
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


def fitted_summary(trainer: FVITrainer) -> dict:
    """A fitted model's keys of ``summary.json``: the environment steps used per learner, the
    trials, the seconds of acting and fitting, each learner's last held-out model error."""
    exp = trainer.experience
    if exp is None:
        return {"model": "known", "env_steps": 0}
    final = [None if e is None else round(e, 6)
             for e in last_finite(trainer.history["model_error"][:, :trainer.completed])]
    return {"model": "fitted", "env_steps": exp.env_steps, "env_trials": exp.trials,
            "env_steps_budget": exp.budget, "act_s": exp.act_s, "final_model_error": final}


def last_finite(history: torch.Tensor) -> list[float | None]:
    """Each learner's last recorded value of a ``(P, K)`` history (NaN: not recorded)."""
    return [float(r[~r.isnan()][-1]) if bool((~r.isnan()).any()) else None for r in history]


def result_line(summary: dict) -> str:
    """The run's last line: the end-of-training test first, then the time."""
    interrupted = (f" (interrupted after {summary['iterations_run']}/{summary['iterations']} "
                   f"iterations)" if summary["status"] == "interrupted" else "")
    data = (f" | {summary['env_steps']:,} env steps per learner"
            if summary.get("model") == "fitted" else "")
    return (f"{final.headline(summary)}{data} | {summary['train_s']:.1f} s training, "
            f"{summary['test_s']:.1f} s tests{interrupted}")
