"""The action cost ``h(u)`` of eq. 3.19 for which the value-gradient policy is greedy.

The policy ``u = u_max s(B^T dV/dx / c)`` (eq. 3.20) maximises ``r(x, u) - h(u) + dV/dx . f(x, u)``
for a control-affine ``f = a(x) + B(x) u`` exactly when ``h'(u) = c s^{-1}(u / u_max)`` per action
dimension. Integrated from ``h(0) = 0``:

- ``squash="atan"``, ``s(z) = (2/pi) atan(pi z / 2)``:
  ``h(u) = -(4 c u_max / pi^2) ln cos(pi u / (2 u_max))``;
- ``squash="clip"``, ``s(z) = clip(z, -1, 1)``: ``h(u) = c u^2 / (2 u_max)`` on ``|u| < u_max``.

The learners subtract ``h(u)`` from the plant's reward rate where ``policy.action_cost`` is true
(docs/fvi.md#the-action-cost): the value then belongs to the problem the policy is greedy for.
"""

from __future__ import annotations

import math

import torch

# the atan cost is infinite at |u| = u_max; an action is kept this far inside the bound
EDGE = 1e-6


def action_cost(u: torch.Tensor, u_max: float, c: float, squash: str = "atan") -> torch.Tensor:
    """``h(u)`` summed over the last (action) dimension: ``(..., m) -> (...)``, ``>= 0``."""
    if squash == "atan":
        ratio = (u / u_max).clamp(-1 + EDGE, 1 - EDGE)
        h = -(4 * c * u_max / math.pi ** 2) * torch.log(torch.cos(0.5 * math.pi * ratio))
    elif squash == "clip":
        h = c * u ** 2 / (2 * u_max)
    else:
        raise ValueError(f"squash must be 'atan' or 'clip', got {squash!r}")
    return h.sum(-1)
