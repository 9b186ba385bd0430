"""Continuous fitted value iteration (Lutter et al., "Value Iteration in Continuous Actions,
States and Time", ICML 2021, cFVI): the value target and its fit, for a population.

The greedy action is the thesis's value-gradient policy (eq. 3.20, ``ValueGradientPolicy``),
which is optimal for the reward rate ``rho(x, u) = r(x, u) - h(u)`` (eq. 3.19,
``ct.action_cost``). From each sampled state ``x_0`` the model is rolled forward ``H`` steps of
``dt`` under the greedy action of a frozen copy ``V'`` of the value,

    x_{k+1} = step(x_k, u_k),   u_k = u_max s(B(x_k)^T dV'/dx(x_k) / c),

and the value is regressed on the lambda-return of the roll-out (eq. 3.27's discount, exact over
a step: ``gamma = exp(-dt / tau_v)``, a step's reward ``w rho_k`` with ``w = tau_v (1 - gamma)``,
the integral of ``exp(-s / tau_v)`` over the step):

    G_k = w rho_k + gamma ((1 - lambda) V'(x_{k+1}) + lambda G_{k+1}),   G_H = V'(x_H),

the target of ``x_0`` being ``G_0`` (``lambda = 0``: one-step value iteration; ``lambda = 1``:
the ``H``-step return). Where the plant says a state has failed (``failed(x)``: the cart off its
track), the roll-out is absorbed there: from that step on every reward rate is the plant's
``penalty_reward`` and every bootstrap ``tau_v penalty_reward``, the value of that rate forever.

Every tensor carries the population dimension first: the value is ``(P, N, in_dim) -> (P, N,
1)``, and learner ``i``'s target and fit use only its own parameters, states and generator.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import torch

from torch_ctrl.approximators import Approximator
from torch_ctrl.ct.policy import ValueGradientPolicy

Step = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]       # (x, u) -> x after dt
Rate = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]       # (x, u) -> reward rate


def value_and_gradient(value: Approximator, x: torch.Tensor) -> tuple[torch.Tensor,
                                                                      torch.Tensor]:
    """``V(x)`` ``(P, N)`` and ``dV/dx`` ``(P, N, n)`` by one backward pass (eq. 3.18)."""
    x = x.detach().requires_grad_(True)
    with torch.enable_grad():
        v = value(x)[..., 0]
        (g,) = torch.autograd.grad(v.sum(), x)
    return v.detach(), g


class FittedValueIteration:
    """The cFVI target (module docstring) and its minibatch regression.

    Args:
        policy: the greedy law (``act(x, dV/dx)``) with its model gain.
        step: the model's state after ``dt`` under a constant action (RK4 of a known ``f``).
        reward_rate: ``rho(x, u)``, the action cost included where the learner adds it.
        dt: the model step, s.
        tau_v: discount time constant, s.
        horizon: roll-out steps ``H``.
        lam: the lambda of the target, in ``[0, 1]``.
        failed: ``x -> bool`` of a failed state, or ``None``.
        penalty: the reward rate from a failure on (``failed`` only).
    """

    def __init__(self, policy: ValueGradientPolicy, step: Step, reward_rate: Rate, dt: float,
                 tau_v: float, horizon: int, lam: float,
                 failed: Callable[[torch.Tensor], torch.Tensor] | None = None,
                 penalty: float = 0.0) -> None:
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1 step, got {horizon}")
        if not 0.0 <= lam <= 1.0:
            raise ValueError(f"lambda must be in [0, 1], got {lam}")
        self.policy, self.step, self.reward_rate = policy, step, reward_rate
        self.tau_v, self.horizon, self.lam = tau_v, horizon, lam
        self.gamma = math.exp(-dt / tau_v)
        self.weight = tau_v * (1 - self.gamma)
        self.failed, self.penalty = failed, penalty

    def greedy(self, value: Approximator, x: torch.Tensor) -> torch.Tensor:
        """The greedy action of ``value`` at ``x`` ``(P, N, n)`` (eq. 3.20): ``(P, N, m)``."""
        _, g = value_and_gradient(value, x)
        return self.policy.act(x, g).detach()

    def _dead(self, x: torch.Tensor, dead: torch.Tensor) -> torch.Tensor:
        return dead | self.failed(x) if self.failed is not None else dead

    def target(self, frozen: Approximator, x0: torch.Tensor) -> torch.Tensor:
        """The lambda-return ``G_0`` of every state ``x0`` ``(P, N, n)``: ``(P, N)``."""
        rates, values, dead_next, x = [], [], [], x0.detach()
        dead = self._dead(x, torch.zeros(x.shape[:-1], dtype=torch.bool, device=x.device))
        for _ in range(self.horizon):
            v, g = value_and_gradient(frozen, x)
            with torch.no_grad():
                u = self.policy.act(x, g)
                rates.append(torch.where(dead, self.penalty, self.reward_rate(x, u)))
                values.append(v)
                x = self.step(x, u)
                dead = self._dead(x, dead)
                dead_next.append(dead)
        with torch.no_grad():
            values.append(frozen(x)[..., 0])                 # V'(x_H)
            absorbed = self.tau_v * self.penalty
            ret = torch.where(dead, absorbed, values[-1])    # G_H
            for k in reversed(range(self.horizon)):
                v_next = torch.where(dead_next[k], absorbed, values[k + 1])
                ret = self.weight * rates[k] + self.gamma * (
                    (1 - self.lam) * v_next + self.lam * ret)
        return ret

    def rollout(self, value: Approximator, x0: torch.Tensor, steps: int) -> torch.Tensor:
        """States of greedy roll-outs of the model from ``x0`` ``(P, R, n)``: ``(P, R * (steps
        + 1), n)`` (the "RTDP" states of cFVI), stopping none at a failure."""
        states, x = [x0.detach()], x0.detach()
        for _ in range(steps):
            x = self.step(x, self.greedy(value, x)).detach()
            states.append(x)
        return torch.cat(states, 1)

    def fit(self, value: Approximator, x: torch.Tensor, target: torch.Tensor,
            optimizer: torch.optim.Optimizer, epochs: int, batch: int,
            generators: Sequence[torch.Generator], active: torch.Tensor,
            step_scale: torch.Tensor | None = None) -> torch.Tensor:
        """Regress ``value`` on ``target`` ``(P, N)`` at ``x`` for ``epochs`` passes of
        minibatches of ``batch`` states, each learner in its own order (its generator); learners
        not ``active`` keep their weights. ``step_scale`` ``(P,)``: each learner's step is the
        optimizer's times its entry (a learning rate per learner, with the optimizer at
        ``lr = 1``: Adam's and SGD's steps are linear in ``lr``). Returns each learner's mean
        squared error over the last epoch ``(P,)``."""
        if epochs < 1:
            raise ValueError(f"epochs must be >= 1, got {epochs}")
        P, N, n = x.shape
        params = list(value.parameters())
        kept = [p.detach().clone() for p in params]
        batch = min(batch, N)
        per_epoch = N // batch
        for _ in range(epochs):
            order = torch.stack([torch.randperm(N, generator=g) for g in generators]).to(x.device)
            loss_sum = x.new_zeros(P)
            for j in range(per_epoch):
                idx = order[:, j * batch:(j + 1) * batch]
                xb = x.gather(1, idx[..., None].expand(-1, -1, n))
                tb = target.gather(1, idx)
                err = ((value(xb)[..., 0] - tb) ** 2).mean(1)               # (P,)
                optimizer.zero_grad(set_to_none=True)
                torch.where(active, err, 0).sum().backward()
                before = None if step_scale is None else [p.detach().clone() for p in params]
                optimizer.step()
                if before is not None:
                    with torch.no_grad():
                        for p, b in zip(params, before):
                            p.copy_(b + (p - b) * step_scale.view((-1,) + (1,) * (p.dim() - 1)))
                loss_sum += err.detach()
        with torch.no_grad():                 # Adam's momentum moves a masked learner: undo it
            for p, k in zip(params, kept):
                p.copy_(torch.where(active.view((-1,) + (1,) * (p.dim() - 1)), p, k))
        return loss_sum / per_epoch
