"""Cart-pole swing-up (Doya 2000, the cart-pole task; Barto, Sutton and Anderson 1983's plant), an
``ODEPlant``.

A frictionless pole of mass ``m_p`` and half-length ``l`` hinged on a cart of mass ``m_c`` pushed
by a force ``u``; ``theta = 0`` is upright. With ``M = m_c + m_p`` (Florian 2007's corrected
equations, as Gymnasium's ``CartPole``):

    theta_dd = (g sin(theta) - cos(theta) (u + m_p l omega^2 sin(theta)) / M)
               / (l (4/3 - m_p cos(theta)^2 / M))
    x_dd     = (u + m_p l (omega^2 sin(theta) - theta_dd cos(theta))) / M

The state is ``(x, v, theta, omega)``; ``theta`` is unwrapped and periodic for the
approximators. A trial lasts 20 s from the pole hanging down at rest in the middle of the track;
leaving the track (``|x| > track``) or over-rotating (``|theta| > over_rotation``, 5 pi as the
pendulum's) ends it with a penalty (``penalty_time``/``penalty_reward``:
a terminal period, or a one-off terminal reward at ``penalty_time = 0``); ``t_up`` counts the time
with ``|wrap(theta)| < up_angle``; a trial succeeds when ``t_up > success_time``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import torch

from torch_ctrl.systems.plant import ODEPlant, wrap


@dataclass(frozen=True)
class CartPole(ODEPlant):
    """Physical parameters, pure batched dynamics and trial rules (conf/env/cartpole.yaml)."""

    cart_mass: float = 1.0
    pole_mass: float = 0.1
    half_length: float = 0.5
    gravity: float = 9.8
    u_max: float = 10.0
    track: float = 2.4
    v_max: float = 3.0
    omega_max: float = 8.0
    start: str = "fixed"            # "fixed": hanging at rest; "random": theta ~ U[-pi, pi)
    up_angle: float = math.pi / 4
    track_cost: float = 0.0         # r = cos(theta) - track_cost (x / track)^2
    over_rotation: float = 5 * math.pi   # |theta| (unwrapped) that also ends a trial
    penalty_reward: float | None = -1.0  # as the pendulum's (conf/env/cartpole.yaml: -3)

    state_dim: ClassVar[int] = 4
    action_dim: ClassVar[int] = 1
    periodic: ClassVar[tuple[bool, ...]] = (False, False, True, False)
    goal_name: ClassVar[str] = "t_up"
    goal_state: ClassVar[tuple[float, ...]] = (0.0, 0.0, 0.0, 0.0)   # upright at rest (init=lqr)
    labels: ClassVar[tuple[str, ...]] = ("x [m]", "v [m/s]", "theta [rad]", "omega [rad/s]")
    action_label: ClassVar[str] = "force u [N]"     # on the cart, in M x_dd's units
    value_dims: ClassVar[tuple[int, int]] = (2, 3)
    gain_row: ClassVar[int] = 3                 # d omega_dot / du
    RULES: ClassVar[dict[str, object]] = {
        **ODEPlant.RULES, "cart_mass": "positive", "pole_mass": "positive",
        "half_length": "positive", "gravity": "positive", "u_max": "positive",
        "track": "positive", "v_max": "positive", "omega_max": "positive",
        "start": ("fixed", "random"), "up_angle": "positive",
        "track_cost": "nonnegative", "over_rotation": "positive"}

    @property
    def state_low(self) -> list[float]:
        """The region the value covers: the track, ``|v| <= v_max``, every angle, ``|omega| <=
        omega_max`` (the velocity ranges: assumption, docs/plants.md)."""
        return [-self.track, -self.v_max, -math.pi, -self.omega_max]

    @property
    def state_high(self) -> list[float]:
        return [self.track, self.v_max, math.pi, self.omega_max]

    @property
    def state_limits(self) -> tuple[tuple[float, float] | None, ...]:
        """Where a trial ends, per state dimension (the test-trial figure draws them): the
        track's ends ``+-track`` on ``x``; none on ``v`` and ``omega``, and none drawn on
        ``theta``, whose ``over_rotation`` bounds the unwrapped angle the figure shows wrapped."""
        return ((-self.track, self.track), None, None, None)

    def f(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """State derivative ``(..., 4), (..., 1) -> (..., 4)`` (module docstring)."""
        v, theta, omega = x[..., 1], x[..., 2], x[..., 3]
        mp, ml, total = self.pole_mass, self.pole_mass * self.half_length, \
            self.cart_mass + self.pole_mass
        sin, cos = torch.sin(theta), torch.cos(theta)
        push = (u[..., 0] + ml * omega ** 2 * sin) / total
        theta_dd = (self.gravity * sin - cos * push) / (
            self.half_length * (4.0 / 3.0 - mp * cos ** 2 / total))
        x_dd = push - ml * theta_dd * cos / total
        return torch.stack([v, x_dd, omega, theta_dd], dim=-1)

    def reward(self, x: torch.Tensor, u: torch.Tensor | None = None) -> torch.Tensor:
        """``r = cos(theta) - track_cost (x / track)^2``: Doya 2000's swing-up reward, less a
        cost of the cart's distance from the middle (0 by default)."""
        return torch.cos(x[..., 2]) - self.track_cost * (x[..., 0] / self.track) ** 2

    @property
    def random_start(self) -> bool:
        return self.start == "random"

    def initial_state(self, generator: torch.Generator | None) -> torch.Tensor:
        """``(0, 0, pi, 0)``, or ``(0, 0, theta, 0)`` with ``theta ~ U[-pi, pi)``."""
        x = torch.tensor([0.0, 0.0, math.pi, 0.0], dtype=torch.float64)
        if generator is not None:
            x[2] = (torch.rand((), generator=generator, dtype=torch.float64) * 2 - 1) * math.pi
        return x

    def failed(self, x: torch.Tensor) -> torch.Tensor:
        """Off the track (``|x| > track``), or over-rotated (``|theta| > over_rotation``,
        unwrapped: the pendulum's rule of thesis 5.1, which rules out spinning the pole)."""
        return (x[..., 0].abs() > self.track) | (x[..., 2].abs() > self.over_rotation)

    def goal(self, x: torch.Tensor) -> torch.Tensor:
        """Up: ``|wrap(theta)| < up_angle``."""
        return wrap(x[..., 2]).abs() < self.up_angle
