"""Value-gradient greedy policy (thesis section 3.2.2, eq. 3.18-3.20).

With the convex action cost of eq. 3.19 and dynamics linear in ``u``, the greedy action is

    u = u_max s( (1/c) (df/du)^T dV/dx + sigma n ),    s(z) = (2/pi) atan(pi z / 2)

where ``df/du`` is the model gain at ``u = 0`` and ``sigma n`` the exploration noise (3.37-3.38).
``squash="clip"`` replaces the sigmoid by a plain saturation ``clip(z, -1, 1)``: section 7.3's
proposal for starting the controller as a PD law (``torch_ctrl.ct.shaping``).
"""

from __future__ import annotations

import math

import torch

from torch_ctrl.ct.model import KnownModel


def sigmoid(z: torch.Tensor) -> torch.Tensor:
    """``s(z) = 2/pi atan(pi/2 z)``, saturating at ``+-1`` (section 3.2.2)."""
    return (2 / math.pi) * torch.atan((math.pi / 2) * z)


def clip(z: torch.Tensor) -> torch.Tensor:
    """Plain saturation at ``+-1`` (section 7.3: the policy without its sigmoid)."""
    return z.clamp(-1.0, 1.0)


SQUASHES = {"atan": sigmoid, "clip": clip}


class ValueGradientPolicy:
    """``u = u_max s((1/c) (df/du)^T dV/dx + sigma n)`` (eq. 3.20).

    Args:
        model: supplies ``gain_vjp(x, dV/dx)`` (a known or learned dynamics model).
        u_max: action bound.
        c: action cost weight of eq. 3.19.
        squash: ``"atan"`` (the thesis's ``s``) or ``"clip"``.
    """

    def __init__(self, model: KnownModel, u_max: float, c: float, squash: str = "atan") -> None:
        if squash not in SQUASHES:
            raise ValueError(f"squash must be one of {sorted(SQUASHES)}, got {squash!r}")
        self.model, self.u_max, self.c = model, u_max, c
        self.squash = squash      # by name: a compiled step guards its value (a saved step too)

    def act(self, x: torch.Tensor, grad_x: torch.Tensor,
            noise: torch.Tensor | None = None) -> torch.Tensor:
        """Action ``(P, m)`` for states ``x`` and value gradients ``grad_x``; ``noise`` is
        ``sigma n`` (``(P, m)``) or ``None`` for the greedy action."""
        z = self.model.gain_vjp(x, grad_x) / self.c
        if noise is not None:
            z = z + noise
        return self.u_max * SQUASHES[self.squash](z)
