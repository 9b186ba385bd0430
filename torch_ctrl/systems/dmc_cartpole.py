"""A design model of DeepMind Control's cart-pole (``dm_control/cartpole-swingup-v0``): its
dynamics and its smooth reward in closed form, for ``init=lqr`` on the Gymnasium plant (the
learner itself still learns its model from the transitions: docs/gym.md, "The LQR start").

The state is the preset's ``(x, theta, v, omega)``: the slider and hinge of ``cartpole.xml``
(``theta = 0`` upright, positive towards ``+x``), the action ``u`` in ``[-1, 1]`` a force
``gear u`` on the cart. A cart of mass ``m_c`` and a pole of mass ``m_p``, its centre of mass at
``l`` from the hinge and inertia ``I`` about it (the capsule's, MuJoCo's ``body_inertia``), with
``M = m_c + m_p`` and ``J = I + m_p l^2``:

    M x_dd + m_p l cos(theta) theta_dd = F + m_p l omega^2 sin(theta) - b_x v
    J theta_dd + m_p l cos(theta) x_dd = m_p g l sin(theta) - b_theta omega

(``b``: the joints' damping). The reward is the task's own (``dm_control.suite.cartpole``,
smooth), ``upright * centred * small_control * small_velocity`` per step, as a rate over ``dt``.
Left out, as neither acts near the goal: the slider's soft limit at ``|x| = 1.8`` m (the region
reaches 2 m) and MuJoCo's clamp of the action to ``[-1, 1]`` (the learner's actions are inside).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import torch


def _tolerance_gaussian(x: torch.Tensor, margin: float, value_at_margin: float = 0.1
                        ) -> torch.Tensor:
    """``dm_control.utils.rewards.tolerance(x, bounds=(0, 0), margin)`` with its default
    gaussian sigmoid: ``value_at_margin ** ((x / margin) ** 2)``."""
    return torch.exp(math.log(value_at_margin) * (x / margin) ** 2)


@dataclass(frozen=True)
class DMCCartPoleDesign:
    """``cartpole.xml``'s parameters (measured from the MuJoCo model: docs/gym.md)."""

    cart_mass: float = 1.0
    pole_mass: float = 0.1
    com: float = 0.5                 # hinge to the pole's centre of mass, m
    pole_inertia: float = 0.00942459   # about its centre of mass, kg m^2 (the capsule's)
    gravity: float = 9.81
    gear: float = 10.0               # N per unit action
    cart_damping: float = 5e-4
    pole_damping: float = 2e-6
    dt: float = 0.01                 # the control step: the reward rate is r / dt

    state_dim: ClassVar[int] = 4
    action_dim: ClassVar[int] = 1
    u_max: ClassVar[float] = 1.0
    periodic: ClassVar[tuple[bool, ...]] = (False, True, False, False)
    goal_state: ClassVar[tuple[float, ...]] = (0.0, 0.0, 0.0, 0.0)   # upright at rest, centred

    def f(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """State derivative ``(..., 4), (..., 1) -> (..., 4)`` (module docstring), the 2x2
        mass matrix solved in closed form."""
        theta, v, omega = x[..., 1], x[..., 2], x[..., 3]
        mp, ml = self.pole_mass, self.pole_mass * self.com
        big_m, j = self.cart_mass + mp, self.pole_inertia + mp * self.com ** 2
        sin, cos = torch.sin(theta), torch.cos(theta)
        rhs_x = self.gear * u[..., 0] + ml * omega ** 2 * sin - self.cart_damping * v
        rhs_t = ml * self.gravity * sin - self.pole_damping * omega
        det = big_m * j - (ml * cos) ** 2
        x_dd = (j * rhs_x - ml * cos * rhs_t) / det
        theta_dd = (big_m * rhs_t - ml * cos * rhs_x) / det
        return torch.stack([v, omega, x_dd, theta_dd], dim=-1)

    def reward(self, x: torch.Tensor, u: torch.Tensor | None = None) -> torch.Tensor:
        """The task's smooth reward over ``dt``: ``(cos + 1) / 2`` upright, ``(1 + tol(x, 2)) /
        2`` centred, ``(4 + 1 - u^2) / 5`` small control, ``(1 + tol(omega, 5)) / 2`` small
        angular velocity."""
        upright = (torch.cos(x[..., 1]) + 1) / 2
        centred = (1 + _tolerance_gaussian(x[..., 0], 2.0)) / 2
        small_velocity = (1 + _tolerance_gaussian(x[..., 3], 5.0)) / 2
        control = torch.zeros_like(upright) if u is None else u[..., 0]
        small_control = (4 + (1 - control.clamp(-1, 1) ** 2)) / 5
        return upright * centred * small_velocity * small_control / self.dt


@dataclass(frozen=True)
class DMCCartPolePlanningDesign(DMCCartPoleDesign):
    """The design model with the slider's limit as a cost, to plan on (``learner=fvi``,
    ``experiment=dmc_cartpole_fvi``): MuJoCo stops the cart softly at ``|x| = 1.8`` m, the
    closed form lets it run on, so a plan may count on track that is not there. Past the limit
    the reward rate falls by ``limit_cost`` per metre (the task's own rate spans 0 to 100)."""

    slider_limit: float = 1.8
    limit_cost: float = 1000.0

    def reward(self, x: torch.Tensor, u: torch.Tensor | None = None) -> torch.Tensor:
        past = (x[..., 0].abs() - self.slider_limit).clamp(min=0)
        return super().reward(x, u) - self.limit_cost * past
