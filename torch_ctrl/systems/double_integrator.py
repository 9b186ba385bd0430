"""A double integrator with a quadratic reward: the linear-quadratic check of both learners
(docs/fvi.md, "The linear-quadratic plant"; ``env=custom
env._target_=torch_ctrl.systems.double_integrator.DoubleIntegrator``).

``x_dot = (v, u)``, reward rate ``-(x^2 + v^2)``, written as docs/plants.md's tutorial plant.
With ``policy.squash=clip`` and ``policy.action_cost=true`` the learner adds
``h(u) = c u^2 / (2 u_max)`` (``ct.action_cost``), so where ``|u| < u_max`` the problem is LQ
with ``R = c / (2 u_max)``: the optimal value is the discounted LQR value
(``classic.lqr.lqr_value``), against which ``classic.lqr.gradient_error`` measures a learned one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch

from torch_ctrl.systems.plant import ODEPlant


@dataclass(frozen=True)
class DoubleIntegrator(ODEPlant):
    """``x_dot = (v, u)``, reward ``-(x^2 + v^2)``, the value's region ``|x|, |v| <= 2``;
    trials of 5 s from ``(1, 0)``, the goal ``|x|, |v| < 0.1``. ``u_max`` 20 keeps the LQR law
    unsaturated over ``|x|, |v| <= 1`` for ``c`` 4."""

    u_max: float = 20.0
    dt: float = 0.01
    trial_time: float = 5.0
    success_time: float = 2.0

    state_dim: ClassVar[int] = 2
    action_dim: ClassVar[int] = 1
    periodic: ClassVar[tuple[bool, ...]] = (False, False)
    goal_state: ClassVar[tuple[float, ...]] = (0.0, 0.0)
    RULES: ClassVar[dict] = {**ODEPlant.RULES, "u_max": "positive"}

    @property
    def state_low(self) -> list[float]:
        return [-2.0, -2.0]

    @property
    def state_high(self) -> list[float]:
        return [2.0, 2.0]

    def f(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return torch.stack([x[..., 1], u[..., 0]], dim=-1)

    def reward(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return -(x ** 2).sum(-1)

    def initial_state(self, generator: torch.Generator | None) -> torch.Tensor:
        return torch.tensor([1.0, 0.0], dtype=torch.float64)

    def goal(self, x: torch.Tensor) -> torch.Tensor:
        return x.abs().amax(-1) < 0.1
