"""A value that peaks at the goal by construction (Lutter et al., ICML 2021, cFVI, eq. 14).

    V(x) = V* - (z - z*)^T (L(z) L(z)^T + eps I) (z - z*)

``L(z)`` is the lower-triangular output of a tanh MLP whose output bias starts at ``l_0`` on the
diagonal: a network started near ``L = 0`` starts at the form's saddle (its gradient in ``L`` is
``2 (z - z*) (z - z*)^T L``), where a learner can stay stuck; with ``l_0 > 0`` every learner starts
near the bowl ``V* - (l_0^2 + eps) |z - z*|^2``, and the bias stays free to learn (a value whose
ridge runs far from the goal, the pendulum's, needs ``L^T (z - z*)`` near 0 along it).

``z`` are the input features (``(cos theta, sin theta)`` for a periodic dimension, the others
scaled to ``[-1, 1]``: ``MLP.encode``), ``z*`` those of the plant's ``goal_state``, ``L(z)`` a
lower-triangular matrix that a tanh MLP outputs (its ``d (d + 1) / 2`` entries), ``V*`` the peak
(fixed, or learned per learner: ``learn_peak``). The quadratic form is positive semi-definite for every weight, and definite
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
        peak: ``V*`` of every learner at the start.
        learn_peak: learn ``V*`` (``False``: it stays at ``peak``, the exact value where the
            goal is an equilibrium of the largest reward rate: ``tau_v rho(goal, 0)``).
        offset: ``l_0``, the start of ``L``'s diagonal (module docstring).
    """

    def __init__(self, population: int, low: Sequence[float], high: Sequence[float],
                 goal: Sequence[float], out_dim: int = 1, hidden: Sequence[int] = (64, 64),
                 periodic: Sequence[bool] | None = None, eps: float = 1e-3,
                 peak: float = 0.0, offset: float = 1.0, learn_peak: bool = False) -> None:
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
        peak_start = torch.full((population, 1), self.initial_peak, dtype=torch.float64)
        if learn_peak:
            self.peak = nn.Parameter(peak_start)
        else:
            self.register_buffer("peak", peak_start)
        self.register_buffer("goal", torch.tensor([float(g) for g in goal], dtype=torch.float64))
        rows, cols = torch.tril_indices(d, d)
        self.register_buffer("rows", rows)
        self.register_buffer("scatter", torch.nn.functional.one_hot(cols, d).to(torch.float64))
        self.diagonal = (rows == cols).nonzero().flatten().tolist()   # entries of L_ii

    def reset_parameters(self, generators: Sequence[torch.Generator]) -> None:
        """The factor network as ``MLP.reset_parameters`` (uniform, PyTorch's bounds) with
        ``offset`` added to the output bias of ``L``'s diagonal entries, ``V*`` at ``peak``."""
        self.factor.reset_parameters(generators)
        with torch.no_grad():
            self.factor.biases[-1][:, self.diagonal] += self.offset
            self.peak.fill_(self.initial_peak)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        self.check_input(x)
        diff = self.factor.encode(x) - self.factor.encode(self.goal.to(x.dtype))
        # L^T (z - z*) from L's entries without forming L: entry t = (i, j) adds L_ij d_i to
        # component j (a (P, B, d, d) matrix per state made the value 8x slower)
        y = (self.factor(x) * diff[..., self.rows]) @ self.scatter.to(x.dtype)
        quad = (y ** 2).sum(-1) + self.eps * (diff ** 2).sum(-1)
        return (self.peak[:, None, :] - quad[..., None])
