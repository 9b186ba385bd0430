"""Pendulum swing-up (thesis chapter 5, eq. 5.2), batched and differentiable: an ``ODEPlant``.

``m l^2 theta_dd = -mu theta_d + m g l sin(theta) + u`` with ``theta = 0`` upright. The state is
``x = (theta, omega)``; ``theta`` is kept unwrapped so that over-rotation (``|theta| > 5 pi``) can
be detected, and the approximators treat it as periodic. Its trials (``ODETrials``): 20 s from
``(pi, 0)``; over-rotation starts the terminal second (every step's reward -1, the plant running
on under the policy, the TD learner learning from these steps as usual), then the trial ends;
``t_up`` counts the time with ``|wrap(theta)| < up_angle`` outside the terminal second; a trial
succeeds when ``t_up > success_time``. Both trial ends restart the learner without a terminal TD
update (the thesis's Algorithm 3.1: the last step of a trial is not learned).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import torch

from torch_ctrl.systems.plant import ODEPlant, wrap


@dataclass(frozen=True)
class Pendulum(ODEPlant):
    """Physical parameters, pure batched dynamics and trial rules (section 5.1)."""

    mass: float = 1.0
    length: float = 1.0
    gravity: float = 9.8
    friction: float = 0.01
    u_max: float = 5.0
    omega_max: float = 3.5
    start: str = "fixed"                    # "fixed": (pi, 0); "random": theta ~ U[-pi, pi)
    over_rotation: float = 5 * math.pi
    up_angle: float = math.pi / 4
    penalty_reward: float | None = -1.0     # thesis 5.1's terminal second (ODEPlant's: None)

    state_dim: ClassVar[int] = 2
    action_dim: ClassVar[int] = 1
    periodic: ClassVar[tuple[bool, ...]] = (True, False)
    goal_name: ClassVar[str] = "t_up"
    goal_state: ClassVar[tuple[float, ...]] = (0.0, 0.0)   # upright at rest (init=lqr)
    labels: ClassVar[tuple[str, ...]] = ("theta [rad]", "omega [rad/s]")
    action_label: ClassVar[str] = "torque u [N m]"   # eq. 5.2's u, in m l^2 theta_dd's units
    gain_row: ClassVar[int] = 1             # the model gain figure's row: d omega_dot / du
    RULES: ClassVar[dict[str, object]] = {
        **ODEPlant.RULES, "mass": "positive", "length": "positive", "gravity": "positive",
        "friction": "nonnegative", "u_max": "positive", "omega_max": "positive",
        "start": ("fixed", "random"), "over_rotation": "positive", "up_angle": "positive"}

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

    def reward(self, x: torch.Tensor, u: torch.Tensor | None = None) -> torch.Tensor:
        """``r = cos(theta)`` (eq. 5.6)."""
        return torch.cos(x[..., 0])

    @property
    def random_start(self) -> bool:
        return self.start == "random"

    def initial_state(self, generator: torch.Generator | None) -> torch.Tensor:
        """``(pi, 0)``, or ``(theta, 0)`` with ``theta ~ U[-pi, pi)`` from ``generator``."""
        if generator is None:
            return torch.tensor([math.pi, 0.0], dtype=torch.float64)
        theta = (torch.rand((), generator=generator, dtype=torch.float64) * 2 - 1) * math.pi
        return torch.stack([theta, torch.zeros((), dtype=torch.float64)])

    def failed(self, x: torch.Tensor) -> torch.Tensor:
        """Over-rotation: ``|theta| > over_rotation`` (unwrapped)."""
        return x[..., 0].abs() > self.over_rotation

    def goal(self, x: torch.Tensor) -> torch.Tensor:
        """Up: ``|wrap(theta)| < up_angle``."""
        return wrap(x[..., 0]).abs() < self.up_angle
