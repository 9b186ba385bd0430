"""The one interface every function approximator implements.

An approximator holds the parameters of a whole population of ``P`` independent learners: every
parameter tensor has a leading dimension ``P``, and learner ``i``'s output depends only on row
``i`` of each parameter and of the input. It maps inputs ``x`` of shape ``(P, B, in_dim)`` (``B``
query points per learner) to outputs of shape ``(P, B, out_dim)``. Because the learners are
independent, ``torch.autograd.grad(y.sum(), (x, *params))`` gives every learner's own gradients
(value gradient dV/dx, eq. 3.18; eligibility input dV/dw, eq. 3.29) in one call
(docs/architecture.md#gradients-by-autograd).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


class Approximator(nn.Module):
    """Population-batched function approximator ``(P, B, in_dim) -> (P, B, out_dim)``.

    Subclasses set ``population``, ``in_dim``, ``out_dim``, ``periodic`` and implement
    ``forward`` and ``reset_parameters``.
    """

    population: int
    in_dim: int
    out_dim: int
    periodic: tuple[bool, ...]
    # True where ``forward(x) == bmm(features(x), weight)``: the output is linear in the weights
    # over features that the weights do not change (NRBF), so dV/dw is the features themselves;
    # such an approximator also gives them by ``factors(x)``, ``outer(factors)`` (the features)
    # and ``contract(factors, weight)`` (the output), as the NRBF's product form (5.9)
    linear_in_features: bool = False

    def reset_parameters(self, generators: Sequence[torch.Generator]) -> None:
        """Draw learner ``i``'s initial parameters from ``generators[i]``
        (docs/architecture.md#population-contract)."""
        raise NotImplementedError

    def check_input(self, x: torch.Tensor) -> None:
        """Raise ``ValueError`` naming the expected shape if ``x`` is not ``(P, B, in_dim)``."""
        if x.dim() != 3 or x.shape[0] != self.population or x.shape[2] != self.in_dim:
            raise ValueError(f"{type(self).__name__} expects input of shape (P={self.population}, "
                             f"B, in_dim={self.in_dim}), got {tuple(x.shape)}")


def uniform_per_learner_(param: torch.Tensor, generators: Sequence[torch.Generator],
                         bound: float) -> None:
    """Fill row ``i`` of ``param`` uniformly in ``[-bound, bound]`` from ``generators[i]``
    (drawn in float64, so a learner's start does not depend on the dtype or the population)."""
    with torch.no_grad():
        for i, gen in enumerate(generators):
            u = torch.rand(param.shape[1:], generator=gen, dtype=torch.float64)
            param[i] = ((2 * u - 1) * bound).to(param.dtype)


def wrap_angle(d: torch.Tensor) -> torch.Tensor:
    """Shortest signed angular difference in ``[-pi, pi)`` (thesis section 5.4).

    Its derivative is 1 everywhere except at the wrap point, which is the sign correction the
    thesis's algorithm of section 5.4 applies by hand; autograd gets it for free.
    """
    return torch.remainder(d + torch.pi, 2 * torch.pi) - torch.pi


def as_per_dim(value: float | Sequence[float], n: int, name: str) -> list[float]:
    """Broadcast a scalar or a length-``n`` list to a list of ``n`` floats."""
    if isinstance(value, (int, float)):
        return [float(value)] * n
    values = [float(v) for v in value]
    if len(values) != n:
        raise ValueError(f"{name} must have {n} entries (one per input dimension), got "
                         f"{len(values)}")
    return values
