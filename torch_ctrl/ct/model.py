"""Dynamics models that supply the model gain ``df/du`` to the value-gradient policy (eq. 3.20).

The policy needs only ``(df/du)^T dV/dx`` at ``u = 0``: a vector-Jacobian product, which autograd
computes in one backward pass through ``f`` (docs/architecture.md#gradients-by-autograd).
``KnownModel`` differentiates the system's own ``f``; learned models
(``torch_ctrl.ct.learned_model``) differentiate their network.
"""

from __future__ import annotations

from typing import Protocol

import torch


def gain_vjp(predict, x: torch.Tensor, a: torch.Tensor, action_dim: int) -> torch.Tensor:
    """``(df/du)^T a`` at ``u = 0`` of ``predict(x, u)`` by one backward pass (eq. 3.18, 3.20):
    ``x (..., n)``, ``a (..., n)`` -> ``(..., m)``. Inside ``torch.compile`` the same product
    comes from ``torch.func.vjp`` (the graph then holds the backward pass)."""
    if torch.compiler.is_compiling():
        _, pull = torch.func.vjp(lambda u: predict(x.detach(), u),
                                 x.new_zeros(*x.shape[:-1], action_dim))
        return pull(a.detach())[0]
    u = torch.zeros(*x.shape[:-1], action_dim, dtype=x.dtype, device=x.device,
                    requires_grad=True)
    with torch.enable_grad():
        y = predict(x.detach(), u)
        (g,) = torch.autograd.grad((y * a.detach()).sum(), u)
    return g


class DynamicsSystem(Protocol):
    action_dim: int

    def f(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor: ...


class KnownModel:
    """The true dynamics ``f(x, u)`` of the system; nothing to learn."""

    learns = False

    def __init__(self, system: DynamicsSystem) -> None:
        self.system = system
        self.action_dim = system.action_dim

    def predict(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        """``f(x, u)``."""
        return self.system.f(x, u)

    def gain_vjp(self, x: torch.Tensor, a: torch.Tensor) -> torch.Tensor:
        """``(df/du)^T a`` at ``u = 0`` for a ``(P, n)`` covector ``a`` (eq. 3.18): ``(P, m)``."""
        return gain_vjp(self.predict, x, a, self.action_dim)
