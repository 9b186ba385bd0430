"""Shaping the start of a value-gradient controller (thesis 7.3's proposal: start as PD).

The policy of eq. 3.20 is ``u = u_max s(z)`` with ``z = (1/c) (df/du)^T dV/dx``; section 7.3
proposes to start it as the linear PD law the original controllers began with, by leaving out
the sigmoid (a plain saturation, ``policy.squash=clip``) and shaping ``dV/dx`` as the PD control
surface. ``fit_command`` does that for any approximator, NRBF or MLP alike: a least-squares fit
of the value weights ``w`` so that ``z`` equals a target (the unsaturated PD law, in units of
``u_max``) on a grid of states,

    min_w  sum_x (z(x; w) - z_target(x))^2  +  lam sum_x V(x; w)^2;

the saturation then gives the saturated PD law. (With the thesis's sigmoid the target is
``s^{-1}`` of the PD command, which is steep near saturation and fitted less exactly.)

solved by Levenberg-Marquardt with the Jacobian from ``torch.func`` (``dV/dx`` by autograd
inside the residual, the Jacobian through it). The step is solved in the smaller of its two
forms: ``dw = J^T (J J^T + mu I)^{-1} r`` (the size of the grid, whatever the number of weights:
an MLP's thousands) or ``(J^T J + mu I)^{-1} J^T r`` (the number of weights). The small ``lam``
picks, among the value surfaces with that gradient along ``df/du``, one near zero: the command
fixes ``V`` only along ``df/du``. The gain ``df/du`` is the design model's, constant over the
grid (the docking's lateral error dynamics are linear).

``fit_value`` fits the value itself to a target by the same steps, and ``start_at`` gives a
population that start (``init=lqr``'s, ``torch_ctrl.classic.lqr``): a grid NRBF without a fit.
"""

from __future__ import annotations

import math

import torch
from torch.func import functional_call, grad, jacrev

from torch_ctrl.approximators import Approximator


def fit_command(value: Approximator, gain: torch.Tensor, c: float, states: torch.Tensor,
                target: torch.Tensor, value_weight: float = 1e-4, iterations: int = 30) -> float:
    """Fit a one-learner ``value`` (``population == 1``) in place so that the policy's
    pre-squash command ``z = (1/c) (df/du)^T dV/dx`` equals ``target``; returns the largest
    error of ``z`` on the grid.

    Args:
        value: the value approximator of one learner.
        gain: ``df/du``, ``(n, m)``.
        c: the action cost weight of eq. 3.19.
        states: grid states ``(B, n)``.
        target: target pre-squash commands ``(B, m)`` (``u / u_max`` before saturation).
        value_weight: ``lam`` above.
        iterations: Levenberg-Marquardt steps at most; the Jacobian is reused while its steps
            descend (for an NRBF, whose ``z`` is linear in its weights, one Jacobian serves).
    """
    fit = _Fit(value)
    scale = value_weight ** 0.5

    def command(w: torch.Tensor) -> torch.Tensor:
        grad_x = grad(lambda x: fit.values(w, x).sum())(states)          # (B, n)
        return grad_x @ gain / c

    def residual(w: torch.Tensor) -> torch.Tensor:
        return torch.cat([(command(w) - target).flatten(), scale * fit.values(w, states)])

    flat = fit.solve(residual, iterations)
    return float((command(flat) - target).abs().max())


def fit_value(value: Approximator, states: torch.Tensor, target: torch.Tensor,
              iterations: int = 30) -> float:
    """Fit a one-learner ``value`` in place so that ``V(states)`` equals ``target`` (``(B,)``)
    in least squares (the same Levenberg-Marquardt steps); returns the largest error on
    ``states``."""
    fit = _Fit(value)
    flat = fit.solve(lambda w: fit.values(w, states) - target, iterations, chunk_size=64)
    return float((fit.values(flat, states) - target).abs().max())


class _Fit:
    """Levenberg-Marquardt over the trainable weights of a one-learner approximator, flattened;
    ``solve`` writes the solution into the approximator."""

    def __init__(self, value: Approximator) -> None:
        if value.population != 1:
            raise ValueError(f"a shaped start fits one learner, got population="
                             f"{value.population}")
        self.value = value
        self.params = [(n, p) for n, p in value.named_parameters() if p.requires_grad]
        self.shapes = [p.shape for _, p in self.params]
        self.sizes = [s.numel() for s in self.shapes]

    def unflatten(self, w: torch.Tensor) -> dict[str, torch.Tensor]:
        return {n: t.view(s) for (n, _), t, s in zip(self.params, torch.split(w, self.sizes),
                                                     self.shapes)}

    def values(self, w: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        return functional_call(self.value, self.unflatten(w), (x[None],))[0, :, 0]

    def solve(self, residual, iterations: int, chunk_size: int | None = None) -> torch.Tensor:
        """Minimise ``|residual(w)|^2`` from the approximator's weights; returns ``w``.
        ``chunk_size``: Jacobian rows per backward pass (memory: rows x residual x width)."""
        flat = torch.cat([p.detach().flatten() for _, p in self.params])
        linear = bool(getattr(self.value, "linear_in_features", False))
        r = residual(flat)
        loss = float(r @ r)
        mu, fresh = 1e-9, False
        jac = jacrev(residual, chunk_size=chunk_size)(flat)                # (R, W)
        dual = jac.shape[0] <= jac.shape[1]     # solve in the smaller of the two sizes
        for _ in range(iterations):
            gram = jac @ jac.T if dual else jac.T @ jac
            eye = torch.eye(gram.shape[0], dtype=r.dtype, device=r.device)
            scale_mu = float(gram.diagonal().mean())
            damped = gram + mu * scale_mu * eye
            step = (jac.T @ torch.linalg.solve(damped, r) if dual
                    else torch.linalg.solve(damped, jac.T @ r))
            trial = flat - step
            r_trial = residual(trial)
            new = float(r_trial @ r_trial)
            if new < loss:             # accept; the same Jacobian again while it serves (exact
                drop = loss - new      # for an NRBF, whose residual is linear in its weights)
                flat, r, loss, mu = trial, r_trial, new, max(mu / 10, 1e-12)
                if drop < 1e-10 * max(loss, 1e-30) + 1e-24 and (fresh or linear):
                    break
                if not (linear or fresh) and drop < 1e-3 * loss:
                    # a stale Jacobian that stalls (an MLP's first has no hidden-layer columns)
                    jac, fresh = jacrev(residual, chunk_size=chunk_size)(flat), True
                else:
                    fresh = False
            elif not fresh:            # a stale Jacobian: take a new one
                jac, fresh = jacrev(residual, chunk_size=chunk_size)(flat), True
            else:                      # a fresh one that does not descend: damp more
                mu *= 10
                if mu > 1e6:
                    break
        with torch.no_grad():
            for (_, p), t in zip(self.params, self.unflatten(flat).values()):
                p.copy_(t)
        return flat


def sum_of_blocks(block_weight: torch.Tensor, block_counts: tuple[int, ...],
                  blocks: int) -> torch.Tensor:
    """Grid-NRBF weights ``(prod(block_counts)^blocks, out)`` of ``V(x) = sum_b V_1(x_b)``, the
    sum of one block value ``V_1`` (weights ``block_weight``, ``(prod(block_counts), out)``)
    over ``blocks`` copies of its input (``x = (x_1, ..., x_blocks)``).

    Exact: on a product grid the normalised features factorise over the blocks (5.9), and each
    block's features sum to 1, so ``sum_k w_k Phi~_k(x)`` with ``w_(k_1..k_b) = sum_b
    w1_(k_b)`` is ``sum_b V_1(x_b)``. This gives a joint (MIMO) value the per-block PD-shaped
    start of ``fit_command`` without fitting over the joint grid.
    """
    k = block_weight.shape[0]
    if k != math.prod(block_counts):
        raise ValueError(f"block_weight has {k} rows, block_counts {block_counts} make "
                         f"{math.prod(block_counts)}")
    joint = torch.zeros((1,) * blocks + block_weight.shape[1:], dtype=block_weight.dtype,
                        device=block_weight.device)
    for b in range(blocks):
        shape = [1] * blocks + [block_weight.shape[1]]
        shape[b] = k
        joint = joint + block_weight.reshape(shape)
    return joint.reshape(k ** blocks, block_weight.shape[1])


def start_at(value: Approximator, one: Approximator, target, states: torch.Tensor,
             iterations: int = 30) -> float:
    """Give every learner of ``value`` the start ``V = target`` (``x (B, n) -> (B,)``), made in
    ``one``, a one-learner copy of it (from a seed-free start); returns the largest error
    ``|V - target|`` on ``states`` (``(B, n)``).

    A grid NRBF's weights are the target at its centres: its normalised features sum to one, so
    the value is the target smoothed over a grid spacing (a quasi-interpolant), without a fit
    whatever the number of centres. Any other approximator is fitted by least squares on
    ``states`` (``fit_value``)."""
    if hasattr(one, "grid_states"):
        with torch.no_grad():
            one.weight.copy_(target(one.grid_states()).to(one.weight)[None, :, None])
    else:
        fit_value(one, states, target(states).to(states), iterations)
    with torch.no_grad():
        for mine, t in zip(value.parameters(), one.parameters()):
            mine.copy_(t.to(mine).expand_as(mine))
        return max(float((one(x[None])[0, :, 0] - target(x)).abs().max())
                   for x in torch.split(states.to(torch.float64), 2048))
