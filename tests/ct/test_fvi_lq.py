"""Fitted value iteration on a linear-quadratic plant: the value gradient against the
discounted Riccati solution (issue 31's first target).

The plant is a double integrator ``x_dot = (v, u)`` written as docs/plants.md's tutorial plant,
reward ``-(x^2 + v^2)``; with ``policy.squash=clip`` the action cost the learner adds is
``h(u) = c u^2 / (2 u_max)`` (``ct.action_cost``), so the problem is LQ with ``R = c / (2 u_max)``
wherever ``|u| < u_max``, and ``V(x) = -x^T P x`` with ``A^T P + P A - P / tau_v - P B R^-1 B^T P
+ Q = 0``. ``u_max`` is large enough that the LQR law does not saturate over the compared box
``|x|, |v| <= 1``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import torch

from tests.conftest import make_cfg
from torch_ctrl import experiments
from torch_ctrl.classic.riccati import solve_care
from torch_ctrl.experiments import _fvi
from torch_ctrl.systems.plant import ODEPlant

C, U_MAX, TAU_V = 4.0, 20.0, 1.0          # R = c / (2 u_max) = 0.1


@dataclass(frozen=True)
class DoubleIntegrator(ODEPlant):
    """``x_dot = (v, u)``, reward ``-(x^2 + v^2)``, the value's region ``|x|, |v| <= 2``."""

    u_max: float = U_MAX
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


def riccati_p() -> torch.Tensor:
    """The discounted CARE's ``P`` (``A`` shifted by ``-I / (2 tau_v)``)."""
    a = torch.tensor([[0.0, 1.0], [0.0, 0.0]], dtype=torch.float64) - torch.eye(2) / (2 * TAU_V)
    b = torch.tensor([[0.0], [1.0]], dtype=torch.float64)
    return solve_care(a, b, torch.eye(2, dtype=torch.float64),
                      torch.tensor([[C / (2 * U_MAX)]], dtype=torch.float64))


def test_fitted_value_gradient_is_within_2_percent_of_the_riccati_solution_for_every_learner():
    cfg = make_cfg("env=custom", f"env._target_={__name__}.DoubleIntegrator", "learner=fvi",
                   "approximator=goal_peaked", "approximator.hidden=[32,32]", "population=3",
                   "policy.squash=clip", f"policy.c={C}", f"learner.tau_v={TAU_V}",
                   "learner.iterations=20", "learner.samples=2048", "learner.horizon=20",
                   "learner.test_every=0", "logger.figures=false", "logger.tensorboard=false",
                   "logger.progress_every=0", "dtype=float64")
    experiments.validate(cfg)
    trainer, _, _ = _fvi.build_run(cfg)
    trainer.run()
    p = riccati_p()
    axis = torch.linspace(-1, 1, 21, dtype=torch.float64)
    x = torch.cartesian_prod(axis, axis)
    assert float((2 * x @ p).abs().max() * U_MAX / C) < U_MAX   # the LQR law unsaturated here
    exact = -2 * x @ p                                           # dV/dx of -x^T P x
    xs = x[None].expand(trainer.P, -1, -1).clone().requires_grad_(True)
    (grad,) = torch.autograd.grad(trainer.value(xs).sum(), xs)
    rms = ((grad - exact) ** 2).sum(-1).mean(-1).sqrt() / (exact ** 2).sum(-1).mean().sqrt()
    assert bool((rms < 0.02).all()), f"relative RMS error of dV/dx per learner: {rms.tolist()}"
