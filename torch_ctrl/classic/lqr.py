"""The LQR start of a value function: thesis 7.3's shaped start, generalised to any plant with
dynamics ``f``, a reward and an equilibrium (the goal) where the learner should hold it.

Near the goal ``x*`` (``f(x*, 0) = 0``) the plant is linear, ``d_dot = A d + B u`` with
``d = x - x*``, ``A = df/dx`` and ``B = df/du`` there (autograd); the reward is quadratic,
``r(x* + d) ~ r* - 1/2 d^T Q d`` with ``Q`` minus its Hessian; and the action cost of eq. 3.19
is ``h(u) ~ 1/2 u^T R u`` with ``R = h''(0) = c / u_max`` (the squash has slope 1 at 0). A
quadratic value ``V(x* + d) = tau_v r* - 1/2 d^T P d`` then solves the discounted HJB equation
(3.6) of the reward (3.16) ``r = g(x) - h(u)`` exactly when ``P`` solves the Riccati equation

    0 = Q + A_t^T P + P A_t - P B R^{-1} B^T P,        A_t = A - I / (2 tau_v),

and the value-gradient policy (3.20) on it is, unsaturated, the discounted LQR law
``u = -R^{-1} B^T P d``. ``P`` comes from the stable invariant subspace of the Hamiltonian
matrix (``classic.riccati.solve_care``). The start is that local value, clipped from below at
``floor``: away from the goal the value is flat (the zero start's), so the learner still finds
the way to the goal itself; near it, the greedy policy holds the plant there from the first
trial.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import torch

from torch_ctrl.classic.riccati import solve_care


def linearise(f: Callable, reward: Callable, goal: torch.Tensor, action_dim: int
              ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, float]:
    """``A (n, n)``, ``B (n, m)``, ``Q (n, n)`` (minus the reward's Hessian in ``x``) and the
    reward ``r*`` at ``(goal, u = 0)``, by ``torch.func`` on a batch of one (the protocol's
    ``(..., n)`` members); float64."""
    x = goal.to(torch.float64)
    u = torch.zeros(action_dim, dtype=torch.float64)
    a, b = torch.func.jacrev(lambda s, v: f(s[None], v[None])[0], argnums=(0, 1))(x, u)
    # jacrev twice, not torch.func.hessian (forward over reverse): importing forward mode's
    # decompositions prints 16 DeprecationWarnings of torch's own torch.jit.script use (2.13)
    q = -torch.func.jacrev(torch.func.jacrev(lambda s: reward(s[None], u[None])[0]))(x)
    return a, b, q, float(reward(x[None], u[None])[0])


def discounted_riccati(a: torch.Tensor, b: torch.Tensor, q: torch.Tensor, r: torch.Tensor,
                       tau_v: float) -> torch.Tensor:
    """The stabilising ``P (n, n)`` of the discounted Riccati equation above (``solve_care``
    with ``A_t``). Raises ``ValueError`` where there is none: ``Q`` with a negative eigenvalue
    (the goal is not a maximum of the reward), or a plant that cannot be stabilised there."""
    if torch.linalg.eigvalsh((q + q.T) / 2).min() < -1e-9:
        raise ValueError("the reward's Hessian at the goal is not negative semidefinite: the "
                         "goal is not a local maximum of the reward")
    return solve_care(a - torch.eye(a.shape[0], dtype=a.dtype) / (2 * tau_v), b, q, r)


def value_target(p: torch.Tensor, goal: torch.Tensor, periodic: Sequence[bool], top: float,
                 floor: float) -> Callable[[torch.Tensor], torch.Tensor]:
    """``x (..., n) -> max(floor, top - 1/2 d^T P d)`` with ``d = x - goal``, periodic
    dimensions wrapped onto ``[-pi, pi)``."""
    wrapped = torch.tensor(list(periodic), dtype=torch.bool)

    def target(x: torch.Tensor) -> torch.Tensor:
        d = x.to(torch.float64) - goal.to(torch.float64)
        d = torch.where(wrapped, torch.remainder(d + math.pi, 2 * math.pi) - math.pi, d)
        return (top - 0.5 * torch.einsum("...i,ij,...j->...", d, p, d)).clamp(min=floor)

    return target


def design_model(plant):
    """What the start is designed on: the plant's ``design`` where it has one (a design model's
    ``f``, ``reward`` and ``goal_state``, for a plant with none of its own: a Gymnasium
    environment, ``env.design``), else the plant itself."""
    design = getattr(plant, "design", None)
    return plant if design is None else design


def lqr_value(plant, c: float, tau_v: float, floor: float
              ) -> tuple[Callable[[torch.Tensor], torch.Tensor], torch.Tensor]:
    """The start's target value of ``plant`` (the ``f``, ``reward`` and ``goal_state`` of its
    ``design_model``; its ``u_max`` and ``periodic``), with ``R = c / u_max``, and the Riccati
    solution ``P`` it is made of."""
    model = design_model(plant)
    goal = torch.tensor(list(model.goal_state), dtype=torch.float64)
    a, b, q, r_goal = linearise(model.f, model.reward, goal, plant.action_dim)
    r = torch.eye(plant.action_dim, dtype=torch.float64) * (c / plant.u_max)
    p = discounted_riccati(a, b, q, r, tau_v)
    return value_target(p, goal, plant.periodic, tau_v * r_goal, floor), p


def gradient_error(value, plant, c: float, tau_v: float, half_width: Sequence[float],
                   points: int = 21) -> torch.Tensor:
    """``(P,)``: the RMS error of ``value``'s ``dV/dx`` (a population approximator) against the
    discounted LQR value's (``lqr_value``: ``-P (x - goal)``) over a grid of ``points`` per
    dimension within ``half_width`` of the goal, relative to the LQR gradient's RMS, per learner.
    Exact for a linear plant with a quadratic reward and an action cost ``c u^2 / (2 u_max)``
    (``policy.squash=clip``, unsaturated); near the goal only, for any other."""
    _, p = lqr_value(plant, c, tau_v, floor=-math.inf)
    goal = torch.tensor(list(design_model(plant).goal_state), dtype=torch.float64)
    axes = [torch.linspace(-w, w, points, dtype=torch.float64) for w in half_width]
    d = torch.cartesian_prod(*axes).reshape(-1, len(axes))
    exact = -d @ p
    w = next(value.parameters())
    xs = (goal + d).to(w.dtype)[None].expand(value.population, -1, -1).clone()
    xs.requires_grad_(True)
    (grad,) = torch.autograd.grad(value(xs).sum(), xs)
    err = ((grad.double() - exact) ** 2).sum(-1).mean(-1).sqrt()
    return err / (exact ** 2).sum(-1).mean().sqrt()
