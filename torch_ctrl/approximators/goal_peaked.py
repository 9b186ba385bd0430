"""A value that peaks at the goal by construction (Lutter et al., ICML 2021, cFVI, eq. 14).

    V(x) = V* - (z - z*)^T (L(z) L(z)^T + eps I) (z - z*)

``L(z) = N(z) + l_0 I``, ``N`` the lower-triangular output of a tanh MLP and ``l_0`` a fixed
diagonal offset: ``N`` starts small, and at ``L = 0`` the form has a saddle (its gradient in ``L``
is ``2 (z - z*) (z - z*)^T L``), where a learner would start stuck; with ``l_0 > 0`` every learner
starts at the bowl ``V* - (l_0^2 + eps) |z - z*|^2``.

``z`` are the input features (``(cos theta, sin theta)`` for a periodic dimension, the others
scaled to ``[-1, 1]``: ``MLP.encode``), ``z*`` those of the plant's ``goal_state``, ``L(z)`` a
lower-triangular matrix that a tanh MLP outputs (its ``d (d + 1) / 2`` entries), ``V*`` a learned
peak per learner. The quadratic form is positive semi-definite for every weight, and definite
with ``eps > 0``, so ``V <= V* = V(goal)`` everywhere and ``dV/dx = 0`` at the goal: the peak
cannot drift off the goal whatever the learner does to the weights (docs/fvi.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from torch_ctrl.approximators.base import Approximator
from torch_ctrl.approximators.mlp import MLP


class GoalPeaked(Approximator):
    """``(P, B, in_dim) -> (P, B, 1)``: ``V* - (z - z*)^T (L L^T + eps I) (z - z*)``.

    Args:
        population: number of independent learners ``P``.
        low, high: per-dimension input range (the features' scaling, ``MLP``).
        goal: the state at which every learner's value peaks (the plant's ``goal_state``).
        out_dim: must be 1 (a value).
        hidden: widths of the tanh layers that output ``L(z)``.
        periodic: per dimension, whether it is an angle (encoded as cos/sin).
        eps: the definite part of the quadratic form (a strict peak for every weight).
        peak: the initial ``V*`` of every learner (learned from there).
        offset: ``l_0``, added to ``L``'s diagonal (module docstring).
    """

    def __init__(self, population: int, low: Sequence[float], high: Sequence[float],
                 goal: Sequence[float], out_dim: int = 1, hidden: Sequence[int] = (64, 64),
                 periodic: Sequence[bool] | None = None, eps: float = 1e-3,
                 peak: float = 0.0, offset: float = 1.0) -> None:
        super().__init__()
        n = len(low)
        if out_dim != 1:
            raise ValueError(f"GoalPeaked is a value (out_dim 1), got out_dim={out_dim}")
        if len(goal) != n:
            raise ValueError(f"goal has {len(goal)} entries, the state {n}")
        if eps < 0:
            raise ValueError(f"eps must be >= 0, got {eps}")
        self.population, self.in_dim, self.out_dim = population, n, 1
        self.periodic = tuple(bool(p) for p in (periodic or [False] * n))
        d = n + sum(self.periodic)
        self.features = d
        self.factor = MLP(population, low, high, out_dim=d * (d + 1) // 2, hidden=hidden,
                          periodic=self.periodic, output_init="uniform")
        self.eps, self.initial_peak, self.offset = float(eps), float(peak), float(offset)
        self.peak = nn.Parameter(torch.full((population, 1), self.initial_peak,
                                            dtype=torch.float64))
        self.register_buffer("goal", torch.tensor([float(g) for g in goal], dtype=torch.float64))
        rows, cols = torch.tril_indices(d, d)
        self.register_buffer("rows", rows)
        self.register_buffer("cols", cols)

    def reset_parameters(self, generators: Sequence[torch.Generator]) -> None:
        """The factor network as ``MLP.reset_parameters`` (uniform, PyTorch's bounds), ``V*`` at
        ``peak``."""
        self.factor.reset_parameters(generators)
        with torch.no_grad():
            self.peak.fill_(self.initial_peak)

    def lower(self, x: torch.Tensor) -> torch.Tensor:
        """``L(z) = N(z) + l_0 I``: ``(P, B, d, d)``, lower-triangular."""
        entries = self.factor(x)
        L = entries.new_zeros(*entries.shape[:-1], self.features, self.features)
        L[..., self.rows, self.cols] = entries
        return L + self.offset * torch.eye(self.features, dtype=L.dtype, device=L.device)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        self.check_input(x)
        diff = self.factor.encode(x) - self.factor.encode(self.goal.to(x.dtype))
        y = (self.lower(x).transpose(-1, -2) @ diff[..., None])[..., 0]     # L^T (z - z*)
        quad = (y ** 2).sum(-1) + self.eps * (diff ** 2).sum(-1)
        return (self.peak[:, None, :] - quad[..., None])
