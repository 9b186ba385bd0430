"""The plant protocol: what the continuous-time learner needs of a system (docs/plants.md).

A plant is physics without state: its sizes, the region its value function covers, its action
bound and step, its reward rate, its dynamics ``f(x, u)`` where it knows them, and ``trials``,
which makes the population runner that steps it through trials (``Trials``); the reward rate
reaches the learner in each step's ``Transition``. The trainer and the ``ct`` task read nothing
else, so any object with these members trains (the pendulum, the cart-pole, a user's own
class; the docking's error models are its physics, its trials the docking's own).

``ODEPlant`` is the shortcut for a plant given by an ordinary differential equation: write
``f``, ``reward``, ``initial_state``, ``failed`` and ``goal``, and it runs trials of ``trial_time``
seconds, integrated by Runge-Kutta 4, ending a trial at a failure with a penalty (thesis 5.1's
terminal second, or a one-off terminal reward), and counting the time spent in the goal region.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import ClassVar, Protocol, runtime_checkable

import torch

from torch_ctrl.systems.transition import Transition


@runtime_checkable
class Trials(Protocol):
    """A population of ``P`` trials stepping in lockstep (docs/plants.md, "Trials")."""

    P: int
    metrics: Sequence[str]          # the per-trial results ``step`` returns, by name

    @property
    def x(self) -> torch.Tensor:    # (P, state_dim), rebound (never written in place) by step
        ...

    @property
    def dt(self) -> float:
        ...

    def step(self, u: torch.Tensor, active: torch.Tensor | None = None) -> Transition: ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


@runtime_checkable
class Plant(Protocol):
    """What a plant gives the learner (docs/plants.md, "The protocol"). Optional members:
    ``f(x, u)``, the dynamics (without it a plant trains with a learned model only), and
    ``reward(x, u)``, the reward rate ``(..., state_dim), (..., action_dim) -> (...)``, where it
    is a function of the learner's state (the docking's is the simulator's port-to-port error:
    its trials give it)."""

    state_dim: int
    action_dim: int
    periodic: Sequence[bool]        # per state dimension: an angle on [-pi, pi)
    u_max: float                    # |u_j| <= u_max (the policy's squash, eq. 3.20)
    goal_name: str                  # the trials' metric of the time in the goal (ct's report)
    success_time: float             # s in the goal that make a trial a success (ct's figures)

    @property
    def state_low(self) -> Sequence[float]:   # the region the approximators cover
        ...

    @property
    def state_high(self) -> Sequence[float]:
        ...

    @property
    def dt(self) -> float:          # the learner's step, s
        ...

    def trials(self, population: int, generators: Sequence[torch.Generator],
               dtype: torch.dtype, device: torch.device, fixed_start: bool = False) -> Trials:
        """The population runner; ``fixed_start``: every trial from the plant's nominal start
        (the test trial, figure 5.4)."""
        ...


def rk4(f, x: torch.Tensor, u: torch.Tensor, h: float) -> torch.Tensor:
    """One Runge-Kutta 4 step of ``x_dot = f(x, u)`` over ``h`` s, ``u`` held."""
    k1 = f(x, u)
    k2 = f(x + 0.5 * h * k1, u)
    k3 = f(x + 0.5 * h * k2, u)
    k4 = f(x + h * k3, u)
    return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def wrap(angle: torch.Tensor) -> torch.Tensor:
    """``angle`` mapped onto ``[-pi, pi)``."""
    return torch.remainder(angle + math.pi, 2 * math.pi) - math.pi


@dataclass(frozen=True)
class ODEPlant:
    """A plant given by ``x_dot = f(x, u)``, with the trial rules of thesis section 5.1.

    Subclasses (dataclasses, every field with a default) set ``state_dim``, ``action_dim``,
    ``periodic``, ``u_max``, ``state_low``/``state_high`` and write ``f``, ``reward``,
    ``initial_state``, ``failed`` and ``goal``; ``RULES`` maps each field to its config check
    (``experiments._plant.RULE_CHECKS``: ``positive``, ``nonnegative``, ``number``,
    ``optional_number``, ``positive_int`` or a tuple of choices).

    A trial lasts ``trial_time`` s. When ``failed(x)`` first holds, the trial ends with a
    penalty: with ``penalty_time > 0`` the plant runs on for ``penalty_time`` s, each step's
    reward ``penalty_reward`` (the pendulum's terminal second, thesis 5.1), then restarts
    without a terminal update; with ``penalty_time = 0`` the trial is terminated at once with the
    one-off reward ``penalty_reward`` (the TD error ``(R - V(x)) / dt``, docs/architecture.md#how-a-trial-ends).
    ``penalty_reward`` ``None`` (the default) is set by ``with_default_penalty(tau_v)``, which the
    ``ct`` task calls: a penalty that makes failing no better than holding the region's worst
    state (``default_penalty_reward``); a subclass may give its own number (the pendulum's -1).
    ``goal_time`` counts the time with ``goal(x)`` outside the penalty; a trial succeeds when it
    exceeds ``success_time``.
    """

    dt: float = 0.02
    substeps: int = 1
    trial_time: float = 20.0
    penalty_time: float = 1.0
    penalty_reward: float | None = None     # None: with_default_penalty's, from the reward
    success_time: float = 10.0

    goal_name: ClassVar[str] = "t_goal"      # the per-trial metric of the time in the goal
    value_dims: ClassVar[tuple[int, int]] = (0, 1)   # the value figure's plane, others at 0
    RULES: ClassVar[dict[str, object]] = {
        "dt": "positive", "substeps": "positive_int", "trial_time": "positive",
        "penalty_time": "nonnegative", "penalty_reward": "optional_number",
        "success_time": "positive"}

    def f(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """State derivative ``(..., n), (..., m) -> (..., n)``."""
        raise NotImplementedError(f"{type(self).__name__} must define f(x, u)")

    def reward(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """Reward rate ``(..., n), (..., m) -> (...)``."""
        raise NotImplementedError(f"{type(self).__name__} must define reward(x, u)")

    def initial_state(self, generator: torch.Generator | None) -> torch.Tensor:
        """A start state ``(state_dim,)``, float64; ``generator`` is ``None`` for a fixed start
        (``random_start`` false), else the learner's own generator."""
        raise NotImplementedError(f"{type(self).__name__} must define initial_state(generator)")

    @property
    def random_start(self) -> bool:
        """Whether ``initial_state`` draws from the learner's generator."""
        return False

    def failed(self, x: torch.Tensor) -> torch.Tensor:
        """``(P,)`` bool: the state that ends a trial with the penalty."""
        return torch.zeros(x.shape[:-1], dtype=torch.bool, device=x.device)

    def goal(self, x: torch.Tensor) -> torch.Tensor:
        """``(P,)`` bool: the state counted in ``goal_time``."""
        raise NotImplementedError(f"{type(self).__name__} must define goal(x)")

    def integrate(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """Advance ``x`` by ``dt`` under constant ``u``: ``substeps`` Runge-Kutta 4 steps."""
        for _ in range(self.substeps):
            x = rk4(self.f, x, u, self.dt / self.substeps)
        return x

    @property
    def trial_steps(self) -> int:
        return round(self.trial_time / self.dt)

    @property
    def penalty_steps(self) -> int:
        return round(self.penalty_time / self.dt)

    @property
    def longest_trial_steps(self) -> int:
        """Steps of the longest trial (time limit and penalty): a block of exploration draws."""
        return self.trial_steps + self.penalty_steps

    def with_default_penalty(self, tau_v: float) -> ODEPlant:
        """This plant, or where ``penalty_reward`` is ``None`` a copy with
        ``default_penalty_reward`` of its lowest reward on the region (``lowest_reward``)."""
        if self.penalty_reward is not None:
            return self
        r_min = lowest_reward(self.reward, self.state_low, self.state_high, self.action_dim,
                              CHECK_POINTS)
        return replace(self, penalty_reward=default_penalty_reward(r_min, tau_v,
                                                                   self.penalty_time))

    def trials(self, population: int, generators: Sequence[torch.Generator],
               dtype: torch.dtype, device: torch.device | str = "cpu",
               fixed_start: bool = False) -> ODETrials:
        if self.penalty_reward is None:
            raise ValueError(f"{type(self).__name__}.penalty_reward is None: give a number, or "
                             f"run plant.with_default_penalty(tau_v) first (docs/plants.md)")
        return ODETrials(self, population, generators, dtype, device, fixed_start)


CHECK_POINTS = 7        # check states per dimension of the region (as init=lqr's grid_points)


def lowest_reward(reward, low: Sequence[float], high: Sequence[float], action_dim: int,
                  points: int) -> float:
    """The lowest reward rate ``reward(x, 0)`` on a grid of ``points`` states per dimension
    over ``[low, high]`` (its corners included), in float64."""
    axes = [torch.linspace(float(lo), float(hi), points, dtype=torch.float64)
            for lo, hi in zip(low, high)]
    states = torch.cartesian_prod(*axes).reshape(-1, len(axes))
    zero = torch.zeros(len(states), action_dim, dtype=torch.float64)
    return float(reward(states, zero).min())


def default_penalty_reward(r_min: float, tau_v: float, penalty_time: float) -> float:
    """A failure penalty that makes failing no better than holding a state of reward ``r_min``
    for ever (worth ``tau_v r_min``): failing is worth about ``R tau_v (1 - exp(-penalty_time
    / tau_v))`` (``penalty_time`` s of the rate ``R``, then a restart without a terminal
    update), or the one-off ``R`` itself at ``penalty_time = 0``. So ``R = r_min / (1 -
    exp(-penalty_time / tau_v))``, or ``tau_v r_min`` at ``penalty_time = 0``; never milder
    than -1 (the pendulum's penalty, for a reward that stays near 0)."""
    if penalty_time == 0:
        return min(-1.0, tau_v * r_min)
    return min(-1.0, r_min / -math.expm1(-penalty_time / tau_v))


class ODETrials:
    """A population of ``ODEPlant`` trials stepping in lockstep, each resetting on its own
    (architecture: the population contract). Metrics: the goal time (named by the plant's
    ``goal_name``), ``duration``, ``success``, ``return``, ``failed`` (1 where the trial
    failed) and ``goal_at_end`` (1 where its last state is in the goal region)."""

    def __init__(self, plant: ODEPlant, population: int, generators: Sequence[torch.Generator],
                 dtype: torch.dtype, device: torch.device | str = "cpu",
                 fixed_start: bool = False) -> None:
        self.plant, self.P, self.generators = plant, population, generators
        self.random = plant.random_start and not fixed_start
        self.dtype, self.device = dtype, torch.device(device)
        self.metrics = (plant.goal_name, "duration", "success", "return", "failed",
                        "goal_at_end")
        z = lambda: torch.zeros(population, dtype=dtype, device=self.device)  # noqa: E731
        self.x = torch.zeros(population, plant.state_dim, dtype=dtype, device=self.device)
        self.steps = torch.zeros(population, dtype=torch.long, device=self.device)
        self.penalty_left = torch.zeros(population, dtype=torch.long, device=self.device)
        self.t_goal, self.ret, self.failed = z(), z(), z()
        self._fixed_start = None          # fixed starts: every learner's, for torch.where
        if not self.random:
            self._fixed_start = self.start_states(torch.arange(population, device=self.device))
        self.reset(torch.ones(population, dtype=torch.bool, device=self.device))

    @property
    def dt(self) -> float:
        return self.plant.dt

    def start_states(self, idx: torch.Tensor) -> torch.Tensor:
        """Start states for learners ``idx``, random ones from each learner's own generator."""
        x = torch.zeros(len(idx), self.plant.state_dim, dtype=self.dtype, device=self.device)
        for k, i in enumerate(idx.tolist()):
            gen = self.generators[i] if self.random else None
            x[k] = self.plant.initial_state(gen)
        return x

    def reset(self, mask: torch.Tensor) -> None:
        """Start a new trial for the learners in ``mask``, by ``torch.where`` (a compiled step
        stays one graph with fixed starts; random starts are drawn outside it, by
        ``_random_starts``)."""
        self.steps = torch.where(mask, 0, self.steps)
        self.penalty_left = torch.where(mask, 0, self.penalty_left)
        self.t_goal = torch.where(mask, 0, self.t_goal)
        self.ret = torch.where(mask, 0, self.ret)
        self.failed = torch.where(mask, 0, self.failed)
        if self._fixed_start is not None:
            start = self._fixed_start
        elif torch.compiler.is_compiling():      # outside the graph (dynamo imported only then)
            start = torch.compiler.disable(self._random_starts)(mask)
        else:
            start = self._random_starts(mask)
        self.x = torch.where(mask[:, None], start, self.x)

    def _random_starts(self, mask: torch.Tensor) -> torch.Tensor:
        """``(P, state_dim)``: a random start for each learner in ``mask`` (zeros elsewhere),
        drawn on the host from the learner's own generator. Never compiled: a compiled step
        calls it eager, through ``torch.compiler.disable`` (a graph break of fixed shapes, where
        tracing it would compile new graphs for every number of restarting learners)."""
        start = torch.zeros_like(self.x)
        idx = mask.nonzero().flatten()
        if len(idx):
            start[idx] = self.start_states(idx)
        return start

    def step(self, u: torch.Tensor, active: torch.Tensor | None = None) -> Transition:
        """Apply ``u`` for one step to the learners in ``active`` (default: all; the others stay
        frozen). Returns the step's reward, how trials ended and the finished trials' metrics
        (each ``(P,)``, meaningful where ``ended``). Ended learners are reset: ``self.x`` then
        holds their new start state."""
        plant = self.plant
        act = (torch.ones(self.P, dtype=torch.bool, device=self.device) if active is None
               else active)
        self.x = torch.where(act[:, None], plant.integrate(self.x, u), self.x)
        self.steps += act.long()
        in_penalty = self.penalty_left > 0
        fail = act & ~in_penalty & plant.failed(self.x)
        if plant.penalty_steps:
            self.penalty_left = torch.where(fail, plant.penalty_steps, self.penalty_left)
            terminated = torch.zeros_like(fail)
        else:
            terminated = fail
        self.failed = torch.where(fail, 1.0, self.failed)
        in_penalty = (self.penalty_left > 0) | terminated
        reward = torch.where(in_penalty, torch.full_like(self.t_goal, plant.penalty_reward),
                             plant.reward(self.x, u))
        in_goal = plant.goal(self.x)
        goal = in_goal & ~in_penalty & act
        self.t_goal += goal.to(self.dtype) * plant.dt
        self.ret += torch.where(terminated, reward, reward * plant.dt) * act.to(self.dtype)
        self.penalty_left = torch.where(in_penalty & act, self.penalty_left - 1,
                                        self.penalty_left)
        done = act & (terminated | (in_penalty & (self.penalty_left == 0))
                      | (~in_penalty & (self.steps >= plant.trial_steps)))
        record = {plant.goal_name: self.t_goal, "duration": self.steps.to(self.dtype) * plant.dt,
                  "success": (self.t_goal > plant.success_time).to(self.dtype),
                  "return": self.ret, "failed": self.failed,
                  "goal_at_end": in_goal.to(self.dtype)}
        self.reset(done)                  # rebinds the metrics: the record keeps these
        return Transition(reward, done, terminated, done, record, penalised=in_penalty)

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {"x": self.x, "steps": self.steps, "penalty_left": self.penalty_left,
                "t_goal": self.t_goal, "ret": self.ret, "failed": self.failed}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        for k, v in state.items():
            setattr(self, "t_goal" if k == "t_up" else k, v.to(self.device))   # t_up: older
