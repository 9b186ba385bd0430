"""Pendulum swing-up (thesis chapter 5, eq. 5.2), batched and differentiable.

``m l^2 theta_dd = -mu theta_d + m g l sin(theta) + u`` with ``theta = 0`` upright. The state is
``x = (theta, omega)``; ``theta`` is kept unwrapped so that over-rotation (``|theta| > 5 pi``) can
be detected, and the approximators treat it as periodic. ``PendulumTrials`` runs a population of
trials with per-learner auto-reset (DESIGN 2.1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import torch

from torch_ctrl.systems.transition import Transition


@dataclass(frozen=True)
class Pendulum:
    """Physical parameters and pure batched dynamics (section 5.1)."""

    mass: float = 1.0
    length: float = 1.0
    gravity: float = 9.8
    friction: float = 0.01
    u_max: float = 5.0
    omega_max: float = 3.5

    state_dim = 2
    action_dim = 1
    periodic = (True, False)

    @property
    def state_low(self) -> list[float]:
        """Lower corner of the region the approximators cover (``omega`` range: assumption)."""
        return [-math.pi, -self.omega_max]

    @property
    def state_high(self) -> list[float]:
        return [math.pi, self.omega_max]

    def f(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """State derivative ``f(x, u)`` (eq. 5.2): ``(..., 2), (..., 1) -> (..., 2)``."""
        theta, omega = x[..., 0], x[..., 1]
        ml2 = self.mass * self.length ** 2
        omega_dot = (-self.friction * omega + self.mass * self.gravity * self.length
                     * torch.sin(theta) + u[..., 0]) / ml2
        return torch.stack([omega, omega_dot], dim=-1)

    def step(self, x: torch.Tensor, u: torch.Tensor, dt: float, substeps: int = 1) -> torch.Tensor:
        """Advance ``x`` by ``dt`` under constant ``u`` with ``substeps`` Runge-Kutta 4 steps."""
        h = dt / substeps
        for _ in range(substeps):
            k1 = self.f(x, u)
            k2 = self.f(x + 0.5 * h * k1, u)
            k3 = self.f(x + 0.5 * h * k2, u)
            k4 = self.f(x + h * k3, u)
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    def reward(self, x: torch.Tensor) -> torch.Tensor:
        """``r = cos(theta)`` (eq. 5.6)."""
        return torch.cos(x[..., 0])


@dataclass(frozen=True)
class TrialSpec:
    """How a pendulum trial runs and is judged (section 5.1)."""

    dt: float = 0.02
    substeps: int = 1
    trial_time: float = 20.0
    start: str = "fixed"                    # "fixed": (pi, 0); "random": theta ~ U[-pi, pi)
    over_rotation: float = 5 * math.pi
    penalty_time: float = 1.0
    penalty_reward: float = -1.0
    up_angle: float = math.pi / 4
    success_time: float = 10.0

    @property
    def trial_steps(self) -> int:
        return round(self.trial_time / self.dt)

    @property
    def penalty_steps(self) -> int:
        return round(self.penalty_time / self.dt)


class PendulumTrials:
    """A population of pendulum trials stepping in lockstep, each resetting on its own.

    Over-rotation (``|theta| > over_rotation``, unwrapped) starts the terminal second: the plant
    keeps running under the policy, every step's reward is ``penalty_reward`` whatever the state,
    and the TD learner learns from these steps as usual; after ``penalty_time`` the trial ends.
    ``t_up`` counts the time with ``|wrap(theta)| < up_angle`` outside the terminal second; a
    trial succeeds when ``t_up > success_time``. Both trial ends (time limit, end of the
    terminal second) restart the learner without a terminal TD update (the thesis's Algorithm
    3.1: the last step of a trial is not learned).
    """

    metrics = ("t_up", "duration", "success", "return")

    def __init__(self, system: Pendulum, spec: TrialSpec, population: int,
                 generators: Sequence[torch.Generator], dtype: torch.dtype,
                 device: torch.device | str = "cpu") -> None:
        self.system, self.spec, self.P = system, spec, population
        self.generators = generators
        self.dtype, self.device = dtype, torch.device(device)
        z = lambda: torch.zeros(population, dtype=dtype, device=self.device)  # noqa: E731
        self.x = torch.zeros(population, 2, dtype=dtype, device=self.device)
        self.steps = torch.zeros(population, dtype=torch.long, device=self.device)
        self.penalty_left = torch.zeros(population, dtype=torch.long, device=self.device)
        self.t_up, self.ret = z(), z()
        self._fixed_start = None          # fixed starts: every learner's, for torch.where
        if spec.start == "fixed":
            self._fixed_start = self.start_states(torch.arange(population, device=self.device))
        self.reset(torch.ones(population, dtype=torch.bool, device=self.device))

    def start_states(self, idx: torch.Tensor) -> torch.Tensor:
        """Start states for learners ``idx``: ``(pi, 0)``, or a random angle from each learner's
        own generator."""
        x = torch.zeros(len(idx), 2, dtype=self.dtype, device=self.device)
        if self.spec.start == "fixed":
            x[:, 0] = math.pi
        else:
            for k, i in enumerate(idx.tolist()):
                x[k, 0] = (torch.rand((), generator=self.generators[i], dtype=torch.float64)
                           * 2 - 1) * math.pi
        return x

    def reset(self, mask: torch.Tensor) -> None:
        """Start a new trial for the learners in ``mask``, by ``torch.where`` (a compiled step
        stays one graph with fixed starts; random starts are drawn outside it, by
        ``_random_starts``)."""
        self.steps = torch.where(mask, 0, self.steps)
        self.penalty_left = torch.where(mask, 0, self.penalty_left)
        self.t_up = torch.where(mask, 0, self.t_up)
        self.ret = torch.where(mask, 0, self.ret)
        if self._fixed_start is not None:
            start = self._fixed_start
        elif torch.compiler.is_compiling():      # outside the graph (dynamo imported only then)
            start = torch.compiler.disable(self._random_starts)(mask)
        else:
            start = self._random_starts(mask)
        self.x = torch.where(mask[:, None], start, self.x)

    def _random_starts(self, mask: torch.Tensor) -> torch.Tensor:
        """``(P, 2)``: a random start state for each learner in ``mask`` (zeros elsewhere), each
        drawn on the host from the learner's own generator (the draws of a learner do not depend
        on the others'). Never compiled: a compiled step calls it eager, through
        ``torch.compiler.disable`` (a graph break of fixed shapes, where tracing it would
        compile new graphs for every number of restarting learners)."""
        start = torch.zeros(self.P, 2, dtype=self.dtype, device=self.device)
        idx = mask.nonzero().flatten()
        if len(idx):
            start[idx] = self.start_states(idx)
        return start

    @property
    def dt(self) -> float:
        return self.spec.dt

    def step(self, u: torch.Tensor, active: torch.Tensor | None = None) -> Transition:
        """Apply ``u`` for one step to the learners in ``active`` (default: all; the others stay
        frozen). Returns the reward of the step, the ``done`` mask (as ``ended`` and
        ``restarted``) and the finished trials' metrics (``t_up``, ``duration``, ``success``,
        ``return``, each of shape ``(P,)``, meaningful where ``done``). Done learners are reset:
        ``self.x`` then holds their new start state."""
        spec = self.spec
        act = (torch.ones(self.P, dtype=torch.bool, device=self.device) if active is None
               else active)
        self.x = torch.where(act[:, None], self.system.step(self.x, u, spec.dt, spec.substeps),
                             self.x)
        self.steps += act.long()
        in_penalty = self.penalty_left > 0
        over = act & ~in_penalty & (self.x[:, 0].abs() > spec.over_rotation)
        self.penalty_left = torch.where(over, spec.penalty_steps, self.penalty_left)
        in_penalty = self.penalty_left > 0
        reward = torch.where(in_penalty, torch.full_like(self.t_up, spec.penalty_reward),
                             self.system.reward(self.x))
        theta = torch.remainder(self.x[:, 0] + math.pi, 2 * math.pi) - math.pi
        up = (theta.abs() < spec.up_angle) & ~in_penalty & act
        self.t_up += up.to(self.dtype) * spec.dt
        self.ret += reward * spec.dt * act.to(self.dtype)
        self.penalty_left = torch.where(in_penalty & act, self.penalty_left - 1,
                                        self.penalty_left)
        done = act & ((in_penalty & (self.penalty_left == 0))
                      | (~in_penalty & (self.steps >= spec.trial_steps)))
        record = {"t_up": self.t_up, "duration": self.steps.to(self.dtype) * spec.dt,
                  "success": (self.t_up > spec.success_time).to(self.dtype),
                  "return": self.ret}
        self.reset(done)                  # rebinds t_up and ret: the record keeps these
        return Transition(reward, done, torch.zeros_like(done), done, record)

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {"x": self.x, "steps": self.steps, "penalty_left": self.penalty_left,
                "t_up": self.t_up, "ret": self.ret}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        for k, v in state.items():
            setattr(self, k, v.to(self.device))
