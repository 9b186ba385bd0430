"""Build the continuous-time learner's parts from a config (shared by the CT experiments).

Sizes the plant decides (input and output dimensions, state ranges, periodic dimensions) are
filled in here from the plant (``torch_ctrl.systems.plant``), not typed twice in the config.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path

import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, ListConfig, OmegaConf

from torch_ctrl.approximators import Approximator
from torch_ctrl.approximators.additive import check_groups
from torch_ctrl.config import (domain, in_range, require, require_bool, require_choice,
                               require_int, require_nonnegative, require_number, require_number_or_list,
                               require_positive, require_positive_int, require_positive_list,
                               select)
from torch_ctrl.classic import lqr
from torch_ctrl.ct import shaping
from torch_ctrl.ct.action_cost import action_cost
from torch_ctrl.ct.exploration import SCHEDULES, FilteredNoise
from torch_ctrl.ct.learned_model import ControlAffineModel, FullModel
from torch_ctrl.ct.model import KnownModel
from torch_ctrl.ct.policy import ValueGradientPolicy
from torch_ctrl.ct.value import ValueLearner
from torch_ctrl.errors import ConfigError
from torch_ctrl.io import command_override
from torch_ctrl.som import placement
from torch_ctrl.trainers.ct_trainer import CTTrainer

APPROXIMATORS = ("torch_ctrl.approximators.NRBF", "torch_ctrl.approximators.MLP",
                 "torch_ctrl.approximators.scattered_nrbf.ScatteredNRBF",
                 "torch_ctrl.approximators.additive.AdditiveNRBF",
                 "torch_ctrl.approximators.goal_peaked.GoalPeaked")
GOAL_PEAKED = "torch_ctrl.approximators.goal_peaked.GoalPeaked"
NORMALISE = ("none", "vario_eta")
DISCRETISATIONS = ("euler", "unit")


def generators(seed: int, population: int) -> list[torch.Generator]:
    """One generator per learner, seeded ``seed + i`` (docs/architecture.md#population-contract)."""
    return [torch.Generator().manual_seed(seed + i) for i in range(population)]


def validate_approximator(cfg: DictConfig, key: str, in_dim: int) -> None:
    """Checks of an approximator group at ``key`` for an input of ``in_dim`` dimensions,
    including the learner defaults of its ``learning`` node (read through ``learner.*``)."""
    target = require(cfg, f"{key}._target_", lambda v: v in APPROXIMATORS,
                     f"one of {list(APPROXIMATORS)}")
    if target.endswith("ScatteredNRBF"):
        if in_dim != 2:
            raise ConfigError(f"{key}._target_={target}: SOM-placed NRBF supports 2-D inputs only")
        placement.validate(cfg, key)
    elif target == GOAL_PEAKED:
        require_positive_list(cfg, f"{key}.hidden", integer=True)
        require_nonnegative(cfg, f"{key}.eps")
        require_nonnegative(cfg, f"{key}.offset")
        require_bool(cfg, f"{key}.learn_peak")
        peak = select(cfg, f"{key}.peak")
        if peak is not None:
            require_number(cfg, f"{key}.peak")
    elif target.endswith("NRBF"):
        require_positive_list(cfg, f"{key}.counts", length=in_dim, integer=True)
        require_number_or_list(cfg, f"{key}.width", length=in_dim, gt=0)
        require_nonnegative(cfg, f"{key}.init_scale")
        if target.endswith("AdditiveNRBF") and select(cfg, f"{key}.groups") is not None:
            require(cfg, f"{key}.groups", lambda v: _covers(v, in_dim),
                    f"a list of distinct groups of state dimensions covering 0..{in_dim - 1}")
    else:
        require_positive_list(cfg, f"{key}.hidden", integer=True)
        require_choice(cfg, f"{key}.output_init", ("zero", "uniform"))
        require_positive(cfg, f"{key}.output_scale")
        require_bool(cfg, f"{key}.skip")
    if select(cfg, f"{key}.learning") is not None:
        require_nonnegative(cfg, f"{key}.learning.eta_v")
        require_choice(cfg, f"{key}.learning.normalise", NORMALISE)


def _covers(groups, in_dim: int) -> bool:
    try:
        check_groups(groups, in_dim)
    except (TypeError, ValueError):
        return False
    return True


def validate_model(cfg: DictConfig, state_dim: int, action_dim: int) -> None:
    """Checks of the ``model`` group: ``known``, ``full`` (over (x, u)) or ``affine``, and the
    noise default of its ``exploration`` node (read through ``policy.exploration``; its
    ``trials``, the pendulum preset's default read through ``trials``, is checked with the
    common keys)."""
    kind = require(cfg, "model.kind", lambda v: v in ("known", "full", "affine"),
                   "one of known, full, affine (the online learner's models; model=fitted is "
                   "learner=fvi's: add learner=fvi)")
    if select(cfg, "model.exploration") is not None:
        require_choice(cfg, "model.exploration.discretisation", DISCRETISATIONS)
    if kind == "known":
        return
    require_nonnegative(cfg, "model.eta_m")
    require_choice(cfg, "model.rule", ("lms", "nlms"))
    require(cfg, "model.nlms_step", lambda v: in_range(v, gt=0, lt=2),
            domain(gt=0, lt=2) + " (NLMS stability)")
    validate_approximator(cfg, "model.network",
                          in_dim=state_dim + action_dim if kind == "full" else state_dim)


def validate_learner(cfg: DictConfig) -> None:
    """Checks of ``learner`` and ``policy`` (thesis: 0 < kappa <= tau_v)."""
    tau_v = require_positive(cfg, "learner.tau_v")
    kappa = require_positive(cfg, "learner.kappa")
    require_choice(cfg, "learner.on_divergence", ("freeze", "stop"))
    require_choice(cfg, "policy.name", ("value_gradient",))
    require_choice(cfg, "policy.squash", ("atan", "clip"))
    if kappa > tau_v:
        raise ConfigError(f"learner.kappa={kappa} is invalid: the thesis requires "
                          f"0 < kappa <= learner.tau_v={tau_v}")
    eta = require(cfg, "learner.eta_v", lambda v: in_range(v, ge=0) or (
        isinstance(v, ListConfig) and len(v) > 0 and all(in_range(e, ge=0) for e in v)),
        "a finite number >= 0, or a list of them (one per learner)")
    if isinstance(eta, ListConfig) and len(eta) != cfg.population:
        raise ConfigError(f"learner.eta_v has {len(eta)} entries but population="
                          f"{cfg.population}: give one per learner or a single number")
    require_choice(cfg, "learner.integrator", ("euler", "exact"))
    for key in ("learner.early_stop", "learner.test_trial", "policy.exploration.enabled"):
        require_bool(cfg, key)
    require_choice(cfg, "learner.normalise", NORMALISE)
    require_number(cfg, "learner.vario_decay", gt=0, lt=1)
    require_positive(cfg, "policy.c")
    if select(cfg, "policy.action_cost") is not None:       # older configs: absent, false
        require_bool(cfg, "policy.action_cost")
    ex = "policy.exploration"
    require_positive(cfg, f"{ex}.tau_n")
    require_nonnegative(cfg, f"{ex}.sigma_0")
    v0 = require_number(cfg, f"{ex}.v0")
    require(cfg, f"{ex}.v1", lambda v: in_range(v, gt=v0), f"a finite number > {ex}.v0={v0}")
    if require_choice(cfg, f"{ex}.schedule", SCHEDULES) == "time_decay" and (
            select(cfg, f"{ex}.decay_time") is not None or select(cfg, "env.duration") is None):
        require_positive(cfg, f"{ex}.decay_time")
    require_choice(cfg, f"{ex}.discretisation", DISCRETISATIONS)


def validate_outputs(cfg: DictConfig) -> None:
    """Checks of ``logger`` and ``resume``, shared by both continuous-time learners."""
    for key in ("checkpoint_every", "progress_every"):
        require_int(cfg, f"logger.{key}", ge=0)
    for key in ("tensorboard", "figures"):
        require_bool(cfg, f"logger.{key}")
    resume = select(cfg, "resume")
    if resume is not None and not (isinstance(resume, str) and Path(resume).is_file()):
        raise ConfigError(f"resume={resume!r}: no such checkpoint file")


def validate_budget(cfg: DictConfig) -> int | None:
    """``trainer.env_steps``: the run's budget in environment steps per learner
    (``CTTrainer.env_steps``), in place of ``trials``; ``None``: bounded by ``trials``. Exactly
    one bounds a run: a preset's ``trials`` yields to ``trainer.env_steps``, a ``trials=`` on
    the same command line is refused."""
    if select(cfg, "trainer.env_steps") is None:
        return None
    steps = require_positive_int(cfg, "trainer.env_steps")
    trials = command_override("trials")
    if trials is not None:
        raise ConfigError(f"trainer.env_steps={steps} and {trials} both bound the run: give "
                          f"one of them")
    return steps


def validate_eval(cfg: DictConfig) -> tuple[int, int] | None:
    """``eval.every`` and ``eval.episodes`` (the greedy test during training): ``(every,
    episodes)``, or ``None`` where ``eval.every`` is null (no evaluation)."""
    if select(cfg, "eval.every") is None:
        if select(cfg, "eval.episodes") is not None:
            raise ConfigError(f"eval.episodes={cfg.eval.episodes}: no evaluation runs without "
                              f"eval.every (trials, or env steps with trainer.env_steps)")
        return None
    every = require_positive_int(cfg, "eval.every")
    episodes = (require_positive_int(cfg, "eval.episodes")
                if select(cfg, "eval.episodes") is not None else 1)
    return every, episodes


def validate_noise_filter(cfg: DictConfig, dt: float) -> None:
    """The thesis's Euler noise filter ``n <- (1 - dt/tau_n) n + (dt/tau_n) N`` is stable only for
    ``dt < 2 tau_n`` (at ``dt = 2 tau_n`` it flips sign every step and its variance grows without
    bound); refuse it beyond, pointing to the exact ``unit`` filter."""
    ex = "policy.exploration"
    if not cfg.policy.exploration.enabled or cfg.policy.exploration.discretisation != "euler":
        return
    tau_n = float(cfg.policy.exploration.tau_n)
    if dt >= 2 * tau_n:
        raise ConfigError(f"{ex}.discretisation=euler with a step of {dt} s >= 2 x {ex}.tau_n "
                          f"= {2 * tau_n} s (tau_n={tau_n}) is unstable (noise filter factor "
                          f"1 - dt/tau_n = {1 - dt / tau_n:g}): use {ex}.discretisation=unit or "
                          f"a larger {ex}.tau_n")


def build_approximator(node: DictConfig, population: int, low: Sequence[float],
                       high: Sequence[float], periodic: Sequence[bool], out_dim: int,
                       gens: Sequence[torch.Generator], dtype: torch.dtype,
                       device: torch.device, goal: dict | None = None) -> Approximator:
    """Instantiate an approximator group, initialise it per learner and move it; ``goal``
    (``goal_of``) gives a goal-peaked value its goal and peak."""
    node = {k: v for k, v in node.items() if k != "learning"}   # learner defaults, not kwargs
    if node["_target_"] == GOAL_PEAKED:
        if goal is None:
            raise ConfigError(f"{node['_target_']} is a value that peaks at the plant's goal: "
                              f"it cannot serve here (a model network)")
        node = {**node, **{k: v for k, v in goal.items() if node.get(k) is None}}
    approx = instantiate(node, population=population, low=list(low), high=list(high),
                         periodic=list(periodic), out_dim=out_dim)
    approx.reset_parameters(gens)
    return approx.to(dtype=dtype, device=device)


def require_goal(cfg: DictConfig, plant) -> None:
    """``approximator=goal_peaked`` needs the plant's ``goal_state`` (its design model's, for a
    Gymnasium plant): a clear refusal where it has none."""
    if select(cfg, "approximator._target_") != GOAL_PEAKED:
        return
    goal = getattr(lqr.design_model(plant), "goal_state", None)
    if goal is None or len(goal) != plant.state_dim:
        raise ConfigError(f"approximator=goal_peaked peaks at the plant's goal_state: "
                          f"env._target_={cfg.env._target_} has none of {plant.state_dim} "
                          f"entries (give the plant a goal_state, docs/plants.md, or use "
                          f"approximator=mlp)")


def reward_rate(cfg: DictConfig, design, u_max: float):
    """``rho(x, u) = r(x, u) - h(u)`` of ``design``'s reward where ``policy.action_cost`` is true
    (``ct.action_cost``), else its ``r(x, u)``."""
    if not OmegaConf.select(cfg, "policy.action_cost", default=False):
        return design.reward
    c, squash = float(cfg.policy.c), cfg.policy.squash
    return lambda x, u: design.reward(x, u) - action_cost(u, u_max, c, squash)


def goal_of(cfg: DictConfig, plant) -> dict | None:
    """A goal-peaked value's ``goal`` (the plant's ``goal_state``) and, unless the config gives
    it, its start ``peak``: ``tau_v rho(goal, 0)``, the value of resting at the goal forever."""
    if cfg.approximator._target_ != GOAL_PEAKED:
        return None
    design = lqr.design_model(plant)
    rho = reward_rate(cfg, design, plant.u_max)
    goal = torch.tensor([list(design.goal_state)], dtype=torch.float64)
    rate = float(rho(goal, torch.zeros(1, plant.action_dim, dtype=torch.float64))[0])
    return {"goal": list(design.goal_state), "peak": float(cfg.learner.tau_v) * rate}


def lqr_start(cfg: DictConfig, plant, value: Approximator) -> float:
    """``init=lqr``: every learner's value starts as the plant's clipped LQR value
    (``classic.lqr``, ``ct.shaping.start_at``); returns the start's largest error on its check
    states: a grid over the region and one over the box where the target exceeds the floor
    (``init.grid_points`` per dimension each; a value other than a grid NRBF is fitted on
    them)."""
    ini = cfg.init
    target, p = lqr.lqr_value(plant, float(cfg.policy.c), float(cfg.learner.tau_v),
                              float(ini.floor))
    low = torch.tensor(list(plant.state_low), dtype=torch.float64)
    high = torch.tensor(list(plant.state_high), dtype=torch.float64)
    goal = torch.tensor(list(lqr.design_model(plant).goal_state), dtype=torch.float64)
    top = float(target(goal[None])[0])
    lam, vecs = torch.linalg.eigh(p)          # the box of 1/2 d^T P d <= top - floor
    inverse = torch.where(lam > 1e-12 * lam.abs().max(), 1 / lam, torch.inf)
    spread = torch.where(vecs ** 2 > 0, vecs ** 2 * inverse, 0.0).sum(-1)
    reach = (2 * max(top - float(ini.floor), 0.0) * spread).sqrt()
    points = int(ini.grid_points)
    states = torch.cat([_grid(low, high, points),
                        _grid(torch.maximum(goal - reach, low), torch.minimum(goal + reach, high),
                              points)])
    one = build_approximator(cfg.approximator, 1, plant.state_low, plant.state_high,
                             plant.periodic, 1, [torch.Generator().manual_seed(int(ini.fit_seed))],
                             torch.float64, torch.device("cpu"))
    return shaping.start_at(value, one, target, states, int(ini.iterations))


def _grid(low: torch.Tensor, high: torch.Tensor, points: int) -> torch.Tensor:
    """``(points^n, n)`` states on a regular grid over the box ``low..high``."""
    axes = [torch.linspace(float(lo), float(hi), points, dtype=torch.float64)
            for lo, hi in zip(low, high)]
    return torch.cartesian_prod(*axes).reshape(-1, len(axes))


def build_value_learner(cfg: DictConfig, value: Approximator, dt: float) -> ValueLearner:
    eta = cfg.learner.eta_v
    eta_v = float(eta) if isinstance(eta, (int, float)) else torch.tensor(list(eta))
    return ValueLearner(value, dt=dt, tau_v=cfg.learner.tau_v, kappa=cfg.learner.kappa,
                        eta_v=eta_v, integrator=cfg.learner.integrator,
                        normalise=cfg.learner.normalise, vario_decay=cfg.learner.vario_decay)


def build_model(cfg: DictConfig, system, population: int, gens: Sequence[torch.Generator],
                dtype: torch.dtype, device: torch.device):
    """The dynamics model named by ``model.kind``; learned networks get their sizes from the
    system (a full model spans ``(x, u)`` with ``u`` in ``[-u_max, u_max]``)."""
    kind = cfg.model.kind
    if kind == "known":
        return KnownModel(system)
    n, m = system.state_dim, system.action_dim
    rule = {"rule": cfg.model.rule, "nlms_step": cfg.model.nlms_step}
    if kind == "full":
        net = build_approximator(cfg.model.network, population,
                                 [*system.state_low, *[-system.u_max] * m],
                                 [*system.state_high, *[system.u_max] * m],
                                 [*system.periodic, *[False] * m], n, gens, dtype, device)
        return FullModel(net, n, m, cfg.model.eta_m, **rule)
    drift, gain = (build_approximator(cfg.model.network, population, system.state_low,
                                      system.state_high, system.periodic, out, gens, dtype,
                                      device) for out in (n, n * m))
    return ControlAffineModel(drift, gain, n, m, cfg.model.eta_m, system.u_max, **rule)


def build_policy(cfg: DictConfig, system, model) -> ValueGradientPolicy:
    return ValueGradientPolicy(model, u_max=system.u_max, c=cfg.policy.c,
                               squash=cfg.policy.squash)


def build_trainer(cfg: DictConfig, env, learner: ValueLearner | None, policy,
                  noise: FilteredNoise | None, **run) -> CTTrainer:
    """The trainer of any continuous-time run (the ``ct`` task, the docking): ``run`` gives its
    bound (``trials`` or ``max_steps``) and hooks; divergence handling and compiling come from
    ``learner.on_divergence`` (``freeze`` for a run without a learner) and ``trainer.*``."""
    learner_cfg = cfg.get("learner")
    on_divergence = learner_cfg.on_divergence if learner_cfg is not None else "freeze"
    return CTTrainer(env, learner, policy, noise, on_divergence=on_divergence,
                     compile=cfg.trainer.compile, action_cost=action_cost_of(cfg, policy),
                     **run)


def action_cost_of(cfg: DictConfig, policy):
    """``u -> h(u)`` of eq. 3.19 for ``policy``'s squash where ``policy.action_cost`` is true
    (``ct.action_cost``), else ``None``."""
    if not OmegaConf.select(cfg, "policy.action_cost", default=False):
        return None
    return functools.partial(action_cost, u_max=policy.u_max, c=float(cfg.policy.c),
                             squash=cfg.policy.squash)


def build_noise(cfg: DictConfig, population: int, action_dim: int, dt: float,
                steps_per_trial: int, gens: Sequence[torch.Generator], dtype: torch.dtype,
                device: torch.device) -> FilteredNoise | None:
    ex = cfg.policy.exploration
    if not ex.enabled:
        return None
    return FilteredNoise(population, action_dim, dt, ex.tau_n, ex.sigma_0, ex.v0, ex.v1,
                         steps_per_trial, gens, dtype, device, schedule=ex.schedule,
                         trials=cfg.trials, discretisation=ex.discretisation,
                         decay_time=ex.get("decay_time"))
