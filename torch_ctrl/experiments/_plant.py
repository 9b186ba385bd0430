"""The plant of a ``ct`` run: chosen by ``env._target_``, its keys checked by its own ``RULES``,
built, and probed against the plant protocol (``torch_ctrl.systems.plant``, docs/plants.md)
before anything trains. Every failure is a ``ConfigError`` naming the plant and the member."""

from __future__ import annotations

import copy
import math
from dataclasses import fields, is_dataclass

import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from torch_ctrl.config import (import_class, is_finite_number, nearest_keys, require,
                               require_choice, require_nonnegative, require_number,
                               require_positive, require_positive_int, require_positive_list,
                               select)
from torch_ctrl.classic import lqr
from torch_ctrl.errors import ConfigError
from torch_ctrl.systems.plant import lowest_reward

RULE_CHECKS = {"positive": require_positive, "nonnegative": require_nonnegative,
               "number": require_number, "positive_int": require_positive_int,
               "optional_number": lambda cfg, key: (None if select(cfg, key) is None
                                                    else require_number(cfg, key)),
               "own": select}      # own: read here, checked by the plant (a ConfigError naming it)
# env.grids: a plant's default NRBF centres per dimension, not a field of the plant
GRIDS = ("value", "full_model", "affine_model")
# env keys the task reads, not fields of the plant: ``grids`` and ``test_episodes`` (the final
# test's episodes per learner, ``test_episodes``)
TASK_KEYS = ("grids", "test_episodes")


def plant_class(cfg: DictConfig) -> type:
    """The class named by ``env._target_`` (a module on the path: the package's or the user's)."""
    if OmegaConf.is_missing(cfg.env, "_target_"):
        raise ConfigError("env._target_ is required: env=custom needs the class of your plant, "
                          "env._target_=my_module.MyPlant (docs/plants.md)")
    target = require(cfg, "env._target_", lambda v: isinstance(v, str) and "." in v,
                     "the plant's class, as module.Class")
    return import_class(target, "env._target_", "the plant")


# env keys that name a class (module.Class) a plant makes: imported here first, so that a
# failure names its real cause in one line (``import_class``) before the plant is made
CLASS_KEYS = {"design": "the design model"}


def import_class_keys(cfg: DictConfig, rules: dict) -> None:
    """Import each class an ``env`` key of ``CLASS_KEYS`` names (``env.design`` of a Gymnasium
    plant), where the plant reads that key; ``none`` or null name no class."""
    for key, what in CLASS_KEYS.items():
        value = cfg.env.get(key) if key in rules else None
        if isinstance(value, str) and value != "none" and "." in value:
            import_class(value, f"env.{key}", what)


def validate_keys(cfg: DictConfig, cls: type) -> None:
    """Check every ``env`` key the plant's ``RULES`` name (``positive``, ``nonnegative``,
    ``number``, ``optional_number`` (a number or null), ``positive_int``, a tuple of choices, or
    ``own``: the plant's constructor checks it and raises a ``ConfigError`` naming the key);
    keys it does not name are refused as unread by the task."""
    rules = getattr(cls, "RULES", None)
    if not isinstance(rules, dict):
        raise ConfigError(f"env._target_={cfg.env._target_}: the plant declares no RULES (a "
                          f"dict from each of its config keys to its check; docs/plants.md)")
    for key, rule in rules.items():
        if key not in cfg.env:
            continue                               # the plant's default applies
        if isinstance(rule, tuple):
            require_choice(cfg, f"env.{key}", rule)
        elif rule in RULE_CHECKS:
            RULE_CHECKS[rule](cfg, f"env.{key}")
        else:
            raise ConfigError(f"env._target_={cfg.env._target_}: RULES[{key!r}]={rule!r} is "
                              f"not a rule: one of {sorted(RULE_CHECKS)} or a tuple of choices")
    for key in (cfg.env.get("grids") or {}):
        if key not in GRIDS:
            raise ConfigError(f"env.grids.{key}: not a grid (one of {list(GRIDS)})")
        require_positive_list(cfg, f"env.grids.{key}", integer=True)
    if "test_episodes" in cfg.env:
        require_positive_int(cfg, "env.test_episodes")
    extra = [key for key in cfg.env if key not in ("_target_", *TASK_KEYS) and key not in rules]
    if extra:
        raise ConfigError("keys the run would ignore:\n  " + "\n  ".join(
            f"env.{key}={cfg.env[key]!r}: task {cfg.task} does not read this key "
            f"({_near(key, rules)}misspelt, or appended with +? env keys it reads: "
            f"{', '.join(rules)})"
            for key in extra))
    if is_dataclass(cls):
        missing = {f.name for f in fields(cls) if f.init} - set(rules)
        if missing:
            raise ConfigError(f"env._target_={cfg.env._target_}: RULES lacks a check for the "
                              f"field(s) {sorted(missing)}")


def _near(key: str, rules: dict) -> str:
    """``did you mean env.dt? `` for a misspelt plant key, else nothing."""
    near = nearest_keys(f"env.{key}", [f"env.{k}" for k in rules])
    return f"did you mean {' or '.join(near)}? " if near else ""


def build_plant(cfg: DictConfig):
    """The plant of ``cfg.env``, instantiated, probed (``check``) and its ``penalty_reward``
    resolved (``with_default_penalty``)."""
    cls = plant_class(cfg)
    validate_keys(cfg, cls)
    import_class_keys(cfg, cls.RULES)
    try:
        plant = instantiate({k: v for k, v in cfg.env.items() if k not in TASK_KEYS})
    except Exception as exc:
        if isinstance(exc.__cause__, ConfigError):     # the plant's own message, naming its key
            raise exc.__cause__ from None
        raise ConfigError(f"env._target_={cfg.env._target_}: the plant refused its keys "
                          f"({exc})") from exc
    check(plant, cfg.env._target_)
    return with_default_penalty(cfg, plant)


def with_default_penalty(cfg: DictConfig, plant):
    """``plant`` with a ``penalty_reward`` of ``None`` (``ODEPlant``'s default, where neither
    the class nor ``env.penalty_reward`` gives a number) replaced by
    ``systems.plant.default_penalty_reward`` at ``learner.tau_v``: failing no better than
    holding the region's worst state (the lowest reward at ``u = 0`` on its check states)."""
    if getattr(plant, "penalty_reward", 0.0) is not None:
        return plant
    return plant.with_default_penalty(require_positive(cfg, "learner.tau_v"))


def derived_penalty(cfg: DictConfig, plant) -> float | None:
    """The ``penalty_reward`` ``with_default_penalty`` derived for this run, or ``None`` where
    the config or the plant's class gave one (a run says the derived value: it depends on
    ``learner.tau_v``)."""
    if "penalty_reward" in cfg.env:
        derived = cfg.env.penalty_reward is None                 # null: asks for the default
    else:
        own = {f.name: f.default for f in fields(plant)} if is_dataclass(plant) else {}
        derived = own.get("penalty_reward", 0.0) is None
    return float(plant.penalty_reward) if derived else None


def test_episodes(cfg: DictConfig) -> int:
    """``env.test_episodes``: the greedy test episodes per learner after training (1 where the
    plant's YAML gives none: a plant with a fixed start repeats it; ``conf/env/gym.yaml``: 10,
    each from its own reset seed)."""
    return int(cfg.env.get("test_episodes") or 1)


def _finite_list(v, n: int) -> bool:
    return (isinstance(v, (list, tuple)) and len(v) == n
            and all(is_finite_number(float(e)) for e in v))


def check(plant, name: str) -> None:
    """Probe ``plant`` against the protocol: sizes, region, bound, step, the shapes ``f``,
    ``reward``, ``failed`` and ``goal`` return on a batch of ``probe_batch`` states and on one of
    two leading axes (``(..., n)``; a batch size no state or action dimension equals, so that
    a transposed result is caught before training at every population size), the trial time a
    whole number of steps, and what the ``ct`` task reports (``goal_name``,
    ``success_time``)."""
    def bad(member: str, why: str) -> ConfigError:
        sep = "" if why.startswith("=") else " "
        return ConfigError(f"plant {name}: {member}{sep}{why} (docs/plants.md, the protocol)")

    for member in ("state_dim", "action_dim", "periodic", "state_low", "state_high", "u_max",
                   "dt", "trials", "goal_name", "success_time"):
        if not hasattr(plant, member):
            raise bad(member, "is missing")
    n, m = plant.state_dim, plant.action_dim
    for member, v in (("state_dim", n), ("action_dim", m)):
        if not isinstance(v, int) or isinstance(v, bool) or v < 1:
            raise bad(member, f"={v!r} must be an integer >= 1")
    periodic = tuple(plant.periodic)
    if len(periodic) != n or not all(isinstance(p, bool) for p in periodic):
        raise bad("periodic", f"={periodic!r} must give one true/false per state dimension "
                              f"(state_dim={n})")
    low, high = list(plant.state_low), list(plant.state_high)
    for member, v in (("state_low", low), ("state_high", high)):
        if not _finite_list([float(e) for e in v], n):
            raise bad(member, f"={v!r} must be {n} finite numbers")
    if not all(a < b for a, b in zip(low, high)):
        raise bad("state_high", f"={high!r} must exceed state_low={low!r} in every dimension")
    for member in ("u_max", "dt"):
        v = getattr(plant, member)
        if not (is_finite_number(v) and v > 0):
            raise bad(member, f"={v!r} must be a finite number > 0")
    for span in ("trial_time", "penalty_time"):
        total = getattr(plant, span, None)
        if total is not None and abs(total / plant.dt - round(total / plant.dt)) > 1e-9:
            raise bad("dt", f"={plant.dt} does not divide {span}={total}")
    for j in (j for j, p in enumerate(periodic) if p):
        if not (math.isclose(low[j], -math.pi) and math.isclose(high[j], math.pi)):
            raise bad("state_low", f"/state_high of the periodic dimension {j} must be -pi, pi "
                                   f"(an angle in radians), not {low[j]}, {high[j]}")
    b = probe_batch(n, m)
    for batch in ((b,), (2, b)):             # a flat batch, and one with two leading axes
        x, u = _probe_states(low, high, batch), torch.full((*batch, m), 0.5 * plant.u_max,
                                                           dtype=torch.float64)
        if hasattr(plant, "f"):
            _probe(bad, "f", lambda: plant.f(x, u), batch, (*batch, n))
        if hasattr(plant, "reward"):
            _probe(bad, "reward", lambda: plant.reward(x, u), batch, batch)
        if hasattr(plant, "initial_state"):                # an ODEPlant's trial rules
            for member in ("failed", "goal"):
                _probe(bad, member, lambda: getattr(plant, member)(x), batch, batch,
                       torch.bool)
    if hasattr(plant, "initial_state"):
        _probe(bad, "initial_state", lambda: plant.initial_state(None), (), (n,))


def probe_batch(n: int, m: int) -> int:
    """The probe's batch size: the first of 3, 5, 7, ... that is neither the state nor the
    action dimension, so that an ``f`` or ``reward`` that puts the batch on the wrong axis
    (``torch.stack([v, a])`` without ``dim=-1``: ``(n, B)`` for ``(B, n)``) cannot return the
    expected shape by coincidence, whatever the population."""
    return next(b for b in range(3, 2 * (n + m) + 5, 2) if b not in (n, m))


def _probe_states(low: list[float], high: list[float], batch: tuple[int, ...]) -> torch.Tensor:
    """``batch`` states spread inside the plant's region (from a quarter to three quarters of
    each dimension's span, all distinct)."""
    count = math.prod(batch)
    t = torch.linspace(0.25, 0.75, count, dtype=torch.float64)[:, None]
    lo, hi = torch.tensor(low, dtype=torch.float64), torch.tensor(high, dtype=torch.float64)
    return (lo + t * (hi - lo)).reshape(*batch, len(low))


def _probe(bad, member: str, call, batch: tuple[int, ...], shape: tuple[int, ...],
           dtype: torch.dtype | None = None) -> None:
    """Call ``member`` on the probe states of shape ``(*batch, n)`` (none: ``batch`` is
    ``()``): a tensor of ``shape`` (and ``dtype``), finite."""
    states = ("a call with generator None" if not batch else f"a batch of {batch[0]} states" if len(batch) == 1
              else f"a batch of states of shape {batch}")
    try:
        out = call()
    except Exception as exc:
        raise bad(member, f"fails on {states} ({type(exc).__name__}: {exc})") from exc
    if not isinstance(out, torch.Tensor) or tuple(out.shape) != shape:
        got = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
        hint = ""
        if isinstance(got, tuple) and sorted(got) == sorted(shape):
            hint = " (the batch on the wrong axis? stack or concatenate along dim=-1)"
        elif isinstance(got, tuple) and batch and batch[-1] not in got:
            hint = (f" (no axis of the batch's {batch[-1]}: reduced over the batch, not the "
                    f"state? reduce along dim=-1)")
        raise bad(member, f"returned {got} for {states}: expected shape {shape}{hint}")
    if dtype is not None and out.dtype != dtype:
        raise bad(member, f"returned {out.dtype} for {states}: expected {dtype}")
    if out.dtype != torch.bool and not torch.isfinite(out).all():
        raise bad(member, f"returned a non-finite value on {states}")


def require_known_model(cfg: DictConfig, plant) -> None:
    """``model=known`` needs the plant's ``f`` (a plant may recommend a learned one: ``model``)."""
    if select(cfg, "model.kind") == "known" and not hasattr(plant, "f"):
        best = getattr(plant, "model", None)
        hint = f"; model={best} is the one that works here" if best else ""
        raise ConfigError(f"model.kind=known: plant {cfg.env._target_}{_id(plant)} has no "
                          f"dynamics f(x, u); learn a model instead (model=affine | nrbf | "
                          f"mlp{hint})")


def require_lqr_start(cfg: DictConfig, plant) -> None:
    """``init=lqr`` needs the ``f``, ``reward`` and ``goal_state`` of the plant, or of its design
    model (``classic.lqr.design_model``): an equilibrium inside the plant's region, where the
    reward has a maximum and the linearised plant can be stabilised (``classic.lqr``)."""
    if select(cfg, "init.kind") != "lqr":
        return
    name = f"{cfg.env._target_}{_id(plant)}"
    model = lqr.design_model(plant)
    if model is not plant:
        name += f" (its design model {type(model).__name__})"

    def bad(member: str, why: str) -> ConfigError:
        return ConfigError(f"init.kind=lqr: plant {name}: {member} {why} (docs/plants.md, "
                           "the LQR start)")

    for member in ("f", "reward", "goal_state"):
        if not hasattr(model, member):
            raise bad(member, "is missing: the LQR start linearises the plant's dynamics and "
                              "reward at its goal state (a Gymnasium plant: env.design, a "
                              "design model that has them)")
    n = plant.state_dim
    try:
        goal = [float(e) for e in model.goal_state]
    except (TypeError, ValueError):
        raise bad("goal_state", f"={model.goal_state!r} must be {n} finite numbers") from None
    if not _finite_list(goal, n) or not all(lo <= g <= hi for g, lo, hi in
                                            zip(goal, plant.state_low, plant.state_high)):
        raise bad("goal_state", f"={goal!r} must be {n} finite numbers inside state_low.."
                                "state_high")
    x = torch.tensor(goal, dtype=torch.float64)
    u = torch.zeros(1, plant.action_dim, dtype=torch.float64)
    drift, r = model.f(x[None], u), model.reward(x[None], u)
    if tuple(drift.shape) != (1, n) or tuple(r.shape) != (1,):
        raise bad("f", f"and reward must map a batch (1, {n}) of states to (1, {n}) and (1,); "
                       f"they give {tuple(drift.shape)} and {tuple(r.shape)}")
    drift = drift[0]
    if drift.abs().max() > 1e-6:
        raise bad("goal_state", f"is not an equilibrium: f(goal_state, 0)={drift.tolist()}")
    try:
        target, _ = lqr.lqr_value(plant, float(cfg.policy.c), float(cfg.learner.tau_v), 0.0)
    except ValueError as exc:
        raise bad("goal_state", f"admits no LQR value: {exc}") from None
    except Exception as exc:      # f or reward that torch.func cannot differentiate
        raise bad("f", f"and reward must be differentiable by torch.func at goal_state "
                       f"({type(exc).__name__}: {exc})") from exc
    top = float(target(x[None])[0])
    floor = lqr_floor(cfg, plant)
    if floor >= top:
        given = (f"init.floor={cfg.init.floor}" if cfg.init.floor is not None else
                 f"init.floor=null (tau_v times the lowest reward on the region's check "
                 f"states: {floor:g})")
        raise ConfigError(f"{given} is invalid: the LQR start would be flat; it must be below "
                          f"tau_v r(goal_state) = {top + 0.0:g}")


def lqr_floor(cfg: DictConfig, plant) -> float:
    """``init=lqr``'s floor: ``init.floor``, or where it is null, 0 (the zero start's value)
    where the reward at the goal is positive (``tau_v r* > 0``: the pendulum's ``cos``), else
    ``tau_v`` times the lowest reward rate (at ``u = 0``) on the region's grid of check states
    (``init.grid_points`` per dimension): the value of the worst state held for ever (a reward
    at most 0, 0 at the goal: docs/plants.md's tutorial plant)."""
    if cfg.init.floor is not None:
        return float(cfg.init.floor)
    model, tau_v = lqr.design_model(plant), float(cfg.learner.tau_v)
    goal = torch.tensor([list(model.goal_state)], dtype=torch.float64)
    zero = torch.zeros(1, plant.action_dim, dtype=torch.float64)
    if tau_v * float(model.reward(goal, zero)[0]) > 0:
        return 0.0
    return tau_v * lowest_reward(model.reward, plant.state_low, plant.state_high,
                                 plant.action_dim, int(cfg.init.grid_points))


def with_lqr_floor(cfg: DictConfig, plant) -> DictConfig:
    """``cfg`` with ``init.floor`` set to ``lqr_floor`` (a copy: the run's own config, which
    its checkpoint records, keeps the null)."""
    resolved = copy.deepcopy(cfg)
    OmegaConf.update(resolved, "init.floor", lqr_floor(cfg, plant))
    return resolved


def require_resumable(cfg: DictConfig, plant) -> None:
    """``resume`` needs a plant whose trials can be saved (``resumable``, default true; a
    plant that is not says why in ``not_resumable``)."""
    if select(cfg, "resume") is not None and not getattr(plant, "resumable", True):
        raise ConfigError(f"resume={cfg.resume}: plant {cfg.env._target_}{_id(plant)} cannot "
                          f"be resumed: {getattr(plant, 'not_resumable', 'it says it is not')}")


def _id(plant) -> str:
    """`` (<id>)`` for a plant over a named environment (a Gymnasium id), else nothing."""
    return f" ({plant.id})" if isinstance(getattr(plant, "id", None), str) else ""

