"""Normalised radial basis function network on a rectangular grid (thesis appendix B, 5.3, 5.4).

Basis ``i`` has centre ``c_i`` on a grid and per-dimension widths ``sigma_j``; the output is
``y = sum_i w_i Phi_i / sum_j Phi_j`` with ``Phi_i = exp(-r_i^2 / 2)`` and
``r_i^2 = sum_j (x_j - c_ij)^2 / sigma_j^2`` (B.7-B.10). On a grid the Gaussian factorises over
dimensions (5.9), and so does its normalisation, because the sum over a grid of a product is the
product of the per-dimension sums. The network therefore evaluates ``sum_j count_j`` exponentials
instead of ``prod_j count_j`` (section 5.3), as a per-dimension softmax of ``-d^2 / (2 sigma^2)``,
which also never underflows to 0/0 far outside the grid. Periodic dimensions measure the
shortest angular distance (section 5.4).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from torch_ctrl.approximators.base import (Approximator, as_per_dim, uniform_per_learner_,
                                          wrap_angle)


class NRBF(Approximator):
    """NRBF network with a grid of ``prod(counts)`` basis functions and ``out_dim`` outputs.

    Args:
        population: number of independent learners ``P``.
        low, high: per-dimension grid range. A periodic dimension spans ``[low, high)`` with
            ``count`` centres spaced ``(high - low) / count``; others put ``count`` centres from
            ``low`` to ``high`` inclusive.
        counts: centres per dimension (15x15 for the pendulum value function).
        out_dim: number of outputs.
        periodic: per dimension, whether it is an angle of period ``high - low``.
        width: per-dimension width ``sigma_j`` as a multiple of that dimension's grid spacing.
        init_scale: learner weights start uniform in ``[-init_scale, init_scale]`` (0: zero).
    """

    linear_in_features = True

    def __init__(self, population: int, low: Sequence[float], high: Sequence[float],
                 counts: Sequence[int], out_dim: int = 1, periodic: Sequence[bool] | None = None,
                 width: float | Sequence[float] = 1.0, init_scale: float = 0.0) -> None:
        super().__init__()
        n = len(counts)
        self.population, self.in_dim, self.out_dim = population, n, out_dim
        self.periodic = tuple(bool(p) for p in (periodic or [False] * n))
        low, high = as_per_dim(low, n, "low"), as_per_dim(high, n, "high")
        widths = as_per_dim(width, n, "width")
        if len(self.periodic) != n:
            raise ValueError(f"periodic must have {n} entries, got {len(self.periodic)}")
        self.counts = tuple(int(c) for c in counts)
        self.init_scale = float(init_scale)
        sigmas = []
        for j, (lo, hi, c, per, wf) in enumerate(zip(low, high, self.counts, self.periodic,
                                                      widths)):
            if c < 1 or not hi > lo or not wf > 0 or (c < 2 and not per):
                raise ValueError(f"NRBF dimension {j}: need high > low, width > 0 and at least "
                                 f"2 centres (1 if periodic); got low={lo}, high={hi}, count={c}, "
                                 f"width={wf}")
            spacing = (hi - lo) / c if per else (hi - lo) / (c - 1)
            centres = (torch.arange(c, dtype=torch.float64) * spacing + lo)
            self.register_buffer(f"centres_{j}", centres)
            sigmas.append(wf * spacing)
        self.register_buffer("sigmas", torch.tensor(sigmas, dtype=torch.float64))
        self.periods = tuple(hi - lo for hi, lo in zip(high, low))
        self.weight = nn.Parameter(torch.zeros(population, math.prod(self.counts), out_dim,
                                               dtype=torch.float64))

    @property
    def num_basis(self) -> int:
        return math.prod(self.counts)

    def centres(self, j: int) -> torch.Tensor:
        return getattr(self, f"centres_{j}")

    def grid_states(self) -> torch.Tensor:
        """Every centre, ``(prod(counts), in_dim)``, in the order of the weights' rows."""
        return torch.cartesian_prod(*[self.centres(j) for j in range(self.in_dim)]).reshape(
            self.num_basis, self.in_dim)

    def reset_parameters(self, generators: Sequence[torch.Generator]) -> None:
        with torch.no_grad():
            self.weight.zero_()
        if self.init_scale > 0:
            uniform_per_learner_(self.weight, generators, self.init_scale)

    def _offset(self, x: torch.Tensor, j: int) -> torch.Tensor:
        """``(x_j - c_j) / sigma_j`` for every centre of dimension ``j``: ``(P, B, count_j)``."""
        d = x[..., j, None] - self.centres(j)
        if self.periodic[j]:
            d = wrap_angle(d * (2 * math.pi / self.periods[j])) * (self.periods[j] / (2 * math.pi))
        return d / self.sigmas[j]

    def factors(self, x: torch.Tensor) -> list[torch.Tensor]:
        """The per-dimension normalised activations ``g_j`` (``(P, B, count_j)`` each) whose
        outer product is ``Phi~`` (5.9)."""
        self.check_input(x)
        return [torch.softmax(-0.5 * self._offset(x, j) ** 2, dim=-1) for j in range(self.in_dim)]

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised activations ``Phi~_i(x)`` (B.9) of shape ``(P, B, prod(counts))``,
        by the product form (5.9)."""
        return self.outer(self.factors(x))

    @staticmethod
    def outer(factors: list[torch.Tensor]) -> torch.Tensor:
        """``Phi~`` from its ``factors`` (5.9): their outer product, flattened,
        ``(P, B, prod(counts))``."""
        phi = None
        for g in factors:
            phi = g if phi is None else (phi[..., :, None] * g[..., None, :]).flatten(-2)
        return phi

    def features_direct(self, x: torch.Tensor) -> torch.Tensor:
        """The same activations by the direct formula B.7-B.10 (reference for tests)."""
        self.check_input(x)
        grids = torch.meshgrid(*[torch.arange(c) for c in self.counts], indexing="ij")
        r2 = 0
        for j, idx in enumerate(grids):
            r2 = r2 + self._offset(x, j)[..., idx.flatten()] ** 2
        phi = torch.exp(-0.5 * r2)
        return phi / phi.sum(-1, keepdim=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``y = sum_i w_i Phi~_i(x)`` (B.8): ``(P, B, in_dim) -> (P, B, out_dim)``. Inside
        ``torch.compile`` by ``forward_factored`` (the same values to rounding)."""
        if torch.compiler.is_compiling():
            return self.forward_factored(x)
        return torch.bmm(self.features(x), self.weight)

    def forward_factored(self, x: torch.Tensor) -> torch.Tensor:
        """``forward`` without the ``prod(counts)`` features (``contract``)."""
        return self.contract(self.factors(x))

    def contract(self, factors: list[torch.Tensor],
                 weight: torch.Tensor | None = None) -> torch.Tensor:
        """``y = Phi~ w`` from the ``factors`` of ``Phi~`` (5.9): the weights (``weight``, default
        the network's), as a ``(count_1, ..., count_n)`` grid, contracted with one factor at a
        time, the last dimension first. Compiled, this is a few vectorised loops, where the sum
        over the flattened grid is a gather per basis function."""
        w = self.weight if weight is None else weight
        P, B = factors[0].shape[:2]
        t = w.view(P, 1, *self.counts, self.out_dim)
        for j in reversed(range(self.in_dim)):
            t = (t * factors[j].view(P, B, *([1] * j), self.counts[j], 1)).sum(-2)
        return t
