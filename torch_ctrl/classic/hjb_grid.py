"""A grid dynamic-programming solver of the discounted HJB equation: a reference value for small
plants (a test oracle for the value learners).

The problem: ``x_dot = f(x, u)`` with one bounded action ``|u| < u_max`` and the reward rate
``rho(x, u)``; the value ``V(x) = max_u(.) int_0^inf exp(-t / tau_v) rho(x(t), u(t)) dt`` solves
the discounted HJB equation

    V(x) / tau_v = max_u [rho(x, u) + dV/dx . f(x, u)].

It is solved by the semi-Lagrangian scheme on a step ``h`` (``step``), with ``u`` held over the
step, ``gamma = exp(-h / tau_v)`` and ``x' = x_next(x, u)`` one Runge-Kutta 4 step of ``f``:

    V(x) = max_u [w0 rho(x, u) + w1 rho(x', u) + gamma V(x')],                            (*)

    w0 + w1 = tau_v (1 - gamma),   w1 = (tau_v^2 (1 - gamma) - tau_v h gamma) / h,

the exact discounted integral of ``rho`` interpolated linearly in time between ``x`` and ``x'``
(trapezoidal in time). With ``w1 = 0`` (the rectangle rule, ``V = max_u [tau_v (1 - gamma)
rho(x, u) + gamma V(x')]``) the scheme's time error is first order in ``h``; with the trapezoid
it is second order, so that a step several times the plants' 0.02 s keeps the value within the
grid's own error. Measured on the tests' linear-quadratic problem (closed-form value) on 161^2
nodes: the rectangle rule's error is 1.2e-2 at its best step (0.02 s) and grows with ``h``; the
trapezoid's is 2.6e-3 at ``h = 0.1``.

``V`` lives on the nodes of a regular grid and is bilinear (multilinear) between them. A
periodic dimension's range ``[low, high)`` is one period (``[-pi, pi)`` for an angle): its nodes
exclude ``high`` and ``x'`` wraps onto it. A non-periodic dimension's nodes include both ends and
``x'`` is clamped onto its range: leaving the box is read as reaching its border, an
approximation of the unbounded problem near the border, so comparisons leave a margin there,
and beyond it wherever the optimal trajectories leave the box: the pendulum's swing-up passes
``|omega| ~ 6`` rad/s, so on its 3.5 rad/s box the value is a speed-capped pendulum's: over
``|omega| <= 2.5`` 0.31 below the unbounded problem's on average, from 0.66 below to 0.10 above
(the cap also brakes for free); a box of 7 rad/s gives the unbounded value (14 rad/s: within 1e-8).

The max over ``u``: ``actions`` evenly spaced values strictly inside the bound,
``u_max k / (K + 1)`` for ``k = -K .. K`` (``actions = 2 K + 1``: ``u = 0`` is one of them), and
then, per node, ``refine`` bisection steps around the best one (candidates ``u +- delta``,
``delta`` halved from half the spacing), which leave the maximiser within
``u_max / ((K + 1) 2^refine)``. Near a smooth maximiser the value lost to the action's resolution
is quadratic in it (``1/2 h''(u) du^2 tau_v`` for an action cost ``h``).

The fixed point of (*) is found by modified policy iteration (Puterman 1994, 6.5): each
*iteration* maximises (*) over ``u`` at every node (the greedy policy and ``T V``; the last
policy's action is kept where the search finds nothing better), then runs ``evaluations`` sweeps
of (*) with that policy held. Plain value iteration would contract by only ``gamma`` per sweep
(0.95 at ``h = 0.05``); the evaluation sweeps are ``2^n`` gathers per node against the search's
``2^n (actions + 2 refine)`` and its RK4 steps, and the pendulum converges in about 10
iterations. It starts from the constant ``min_x max_u r(x, u) / (1 - gamma)`` (``r`` the step
reward of (*)), for which ``T V >= V``, so the iterates rise monotonically to the fixed point. It
stops when the sup-norm Bellman residual ``||T V - V||_inf`` is at most ``tol``; ``V`` is then
within ``tol / (1 - gamma)`` below the fixed point (of the scheme with this action search).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch

from torch_ctrl.systems.plant import rk4

Dynamics = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]   # (..., n), (..., 1) -> (..., n)
RewardRate = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (..., n), (..., 1) -> (...)


@dataclass(frozen=True)
class GridValue:
    """The solution of (*) on a grid: ``axes[d]`` the node coordinates of dimension ``d``,
    ``values`` ``V`` at the nodes ``(n0, n1, ...)``, ``policy`` the greedy action there,
    ``iterations`` the policy improvements run and ``residual`` ``||T V - V||_inf`` of
    ``values``. Calling it interpolates ``V`` multilinearly: ``x (..., n) -> (...)``."""

    axes: tuple[torch.Tensor, ...]
    periodic: tuple[bool, ...]
    values: torch.Tensor
    policy: torch.Tensor
    iterations: int
    residual: float

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        index, weight = _stencil(x.to(self.values.dtype), self.axes, self.periodic)
        nodes = self.values.reshape(-1).index_select(0, index.reshape(-1))
        return (nodes.view(weight.shape) * weight).sum(-1)


def _stencil(x: torch.Tensor, axes: Sequence[torch.Tensor], periodic: Sequence[bool]
             ) -> tuple[torch.Tensor, torch.Tensor]:
    """The flat node indices ``(..., 2^n)`` and multilinear weights ``(..., 2^n)`` of the
    points ``x (..., n)``: periodic dimensions wrapped, the others clamped to their range."""
    lower, upper, frac = [], [], []
    for d, (axis, wraps) in enumerate(zip(axes, periodic)):
        size = axis.numel()
        spacing = float(axis[1] - axis[0])
        s = (x[..., d] - float(axis[0])) / spacing
        if wraps:
            s = torch.remainder(s, size)
            i0 = s.floor().clamp(max=size - 1)
            i1 = torch.remainder(i0 + 1, size)
        else:
            s = s.clamp(0, size - 1)
            i0 = s.floor().clamp(max=size - 2)
            i1 = i0 + 1
        lower.append(i0.long())
        upper.append(i1.long())
        frac.append(s - i0)
    strides = [math.prod(a.numel() for a in axes[d + 1:]) for d in range(len(axes))]
    index, weight = [], []
    for corner in itertools.product((0, 1), repeat=len(axes)):
        index.append(sum((upper[d] if c else lower[d]) * strides[d]
                         for d, c in enumerate(corner)))
        weight.append(math.prod((frac[d] if c else 1 - frac[d]) for d, c in enumerate(corner)))
    return torch.stack(index, -1), torch.stack(weight, -1)


def _check(low: Sequence[float], high: Sequence[float], periodic: Sequence[bool],
           points: Sequence[int], u_max: float, tau_v: float, step: float, actions: int,
           refine: int, evaluations: int, tol: float, max_iterations: int) -> None:
    """``ValueError`` naming the first argument out of its domain."""
    n = len(low)
    for name, seq in (("high", high), ("periodic", periodic), ("points", points)):
        if len(seq) != n:
            raise ValueError(f"{name} has {len(seq)} entries, low has {n}")
    if n == 0:
        raise ValueError("low is empty: the state needs at least one dimension")
    if any(not lo < hi for lo, hi in zip(low, high)):
        raise ValueError(f"low must be below high in every dimension, got {low} and {high}")
    if any(int(p) != p or p < 2 for p in points):
        raise ValueError(f"points must be integers >= 2, got {points}")
    for name, value in (("u_max", u_max), ("tau_v", tau_v), ("step", step), ("tol", tol)):
        if not value > 0:
            raise ValueError(f"{name} must be positive, got {value}")
    for name, value, least in (("actions", actions, 1), ("refine", refine, 0),
                               ("evaluations", evaluations, 0),
                               ("max_iterations", max_iterations, 1)):
        if int(value) != value or value < least:
            raise ValueError(f"{name} must be an integer >= {least}, got {value}")


def solve(f: Dynamics, rho: RewardRate, low: Sequence[float], high: Sequence[float],
          periodic: Sequence[bool], u_max: float, tau_v: float, step: float = 0.05,
          points: Sequence[int] = (256, 257), actions: int = 21, refine: int = 5,
          evaluations: int = 50, tol: float = 1e-7, max_iterations: int = 200,
          dtype: torch.dtype = torch.float64) -> GridValue:
    """The fixed point of the semi-Lagrangian scheme (*) of the discounted HJB equation
    ``V / tau_v = max_u [rho + dV/dx . f]`` on the ``points`` grid of the box ``[low, high]``
    (module docstring: the scheme, the grid, the action search, the iteration).

    ``f(x, u)``: ``(..., n), (..., 1) -> (..., n)``; ``rho(x, u)``: ``(..., n), (..., 1) -> (...)``,
    both batched torch functions, called in ``dtype`` on the whole grid of nodes and actions at
    once (``points`` product times ``actions`` states). Raises ``ValueError`` for an argument out
    of its domain, or when ``max_iterations`` improvements leave the residual above ``tol``.

    The defaults, measured on the pendulum (``tau_v = 1``, the atan cost, |omega| <= 2.5 of its
    3.5 rad/s box) against a 1024 x 1025 solution: 256 x 257 nodes are a reference (mean error
    1.9e-3, median 5.6e-4; up to 0.09 where the value is steep, at the edge of the states the
    bounded action can hold upright) in about 2 s on one core; the step ``h = 0.05`` s balances
    the interpolation error, ``O(dx^2 / h)``, against the trapezoid's ``O(h^2)`` (mean error at
    256 x 257 nodes: 3.0e-3 at ``h = 0.025``, 1.9e-3 at 0.05, 3.1e-3 at 0.1); 21 actions with 5
    bisections are within 2e-5 (mean; 2.4e-4 at most) of 41 with 8; 50 evaluation sweeps
    (``gamma^50 = 0.08``) took 10 iterations where 10 sweeps took 27. ``tol`` bounds the
    distance to the fixed point by ``tol / (1 - gamma) = 2e-6``.
    """
    _check(low, high, periodic, points, u_max, tau_v, step, actions, refine, evaluations, tol,
           max_iterations)
    periodic = tuple(bool(p) for p in periodic)
    axes = tuple(
        torch.arange(n, dtype=dtype) * ((hi - lo) / n) + lo if wraps
        else torch.linspace(lo, hi, n, dtype=dtype)
        for lo, hi, n, wraps in zip(low, high, points, periodic))
    x = torch.stack(torch.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(axes))
    gamma = math.exp(-step / tau_v)
    mass = -tau_v * math.expm1(-step / tau_v)          # tau_v (1 - gamma)
    w1 = (tau_v * mass - tau_v * step * gamma) / step
    w0 = mass - w1

    def backup(u: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Step reward ``(N, A)`` and stencil ``(N, A, 2^n)`` of the actions ``u (N, A)``."""
        xs = x[:, None, :].expand(*u.shape, x.shape[-1])
        us = u[..., None]
        x_next = rk4(f, xs, us, step)
        reward = w0 * rho(xs, us) + w1 * rho(x_next, us)
        return (reward, *_stencil(x_next, axes, periodic))

    def q(v: torch.Tensor, reward: torch.Tensor, index: torch.Tensor, weight: torch.Tensor
          ) -> torch.Tensor:
        """The right side of (*) for the stencils' actions (``index_select`` on the flat index:
        several times faster than advanced indexing on CPU)."""
        return reward + gamma * (v.index_select(0, index.reshape(-1)).view(weight.shape)
                                 * weight).sum(-1)

    half = (actions - 1) / 2
    grid_u = u_max * (torch.arange(actions, dtype=dtype) - half) / (half + 1)
    grid = backup(grid_u.expand(x.shape[0], actions))
    v = torch.full((x.shape[0],), float(grid[0].amax(-1).amin()) / (1 - gamma), dtype=dtype)
    residual = math.inf
    held = None       # the last policy: its actions and their step rewards and stencils
    for iteration in range(1, max_iterations + 1):
        best, k = q(v, *grid).max(-1)
        u = grid_u[k]
        delta = u_max / (2 * (half + 1))
        for _ in range(refine):
            candidates = torch.stack([u - delta, u + delta], -1)
            value, side = q(v, *backup(candidates)).max(-1)
            better = value > best
            u = torch.where(better, candidates.gather(-1, side[:, None])[:, 0], u)
            best = torch.where(better, value, best)
            delta /= 2
        if held is not None:    # never below the last policy: T V >= V, the monotone rise
            value = q(v, *held[1:])
            better = value > best
            u = torch.where(better, held[0], u)
            best = torch.where(better, value, best)
        residual = float((best - v).abs().amax())
        if residual <= tol:
            break
        held = (u, *(t[:, 0] for t in backup(u[:, None])))
        v = best
        for _ in range(evaluations):
            v = q(v, *held[1:])
    else:
        raise ValueError(f"no convergence: the residual is {residual:.3g} > tol = {tol:g} after "
                         f"max_iterations = {max_iterations}")
    shape = tuple(int(p) for p in points)
    return GridValue(axes, periodic, v.reshape(shape), u.reshape(shape), iteration, residual)
