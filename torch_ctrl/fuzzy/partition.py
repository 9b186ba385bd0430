"""Fuzzy partition of a 2-D input by triangular membership functions on a rectangular grid.

Each input dimension has sorted vertices ``c_0 < ... < c_{N-1}``; the membership of vertex ``i`` is
the triangle that is 1 at ``c_i`` and 0 at its neighbours, so the memberships of a point sum to 1
and at most two are non-zero per dimension. A rule (fuzzy cell) is a pair of vertices; its firing
strength is the product of the two memberships, so a point fires the four rules at the corners of
its grid cell. Inputs outside the grid are clamped to its edge. A consequent table interpolated by
these strengths is the piecewise-bilinear interpolation of the table, which reproduces any
function linear in both inputs exactly (thesis 7.1: the fuzzy extension of a look-up table).
"""

from __future__ import annotations

import torch


class TriangularGrid:
    """Rules over ``(x_0, x_1)``: ``len(v0) * len(v1)`` of them, rule ``i * len(v1) + k``."""

    def __init__(self, v0: torch.Tensor, v1: torch.Tensor) -> None:
        self.v0, self.v1 = v0, v1
        self.n_rules = len(v0) * len(v1)

    def vertices(self) -> torch.Tensor:
        """Rule centres (R, 2)."""
        a, b = torch.meshgrid(self.v0, self.v1, indexing="ij")
        return torch.stack([a.reshape(-1), b.reshape(-1)], 1)

    @staticmethod
    def _locate(v: torch.Tensor, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        i = (torch.searchsorted(v, x.contiguous()) - 1).clamp(0, len(v) - 2)
        lo, hi = v[i], v[i + 1]
        return i, ((x - lo) / (hi - lo)).clamp(0.0, 1.0)

    def __call__(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Indices and firing strengths (each (..., 4)) of the rules fired by ``x`` (..., 2)."""
        i, a = self._locate(self.v0, x[..., 0])
        k, b = self._locate(self.v1, x[..., 1])
        n1 = len(self.v1)
        base = i * n1 + k
        idx = torch.stack([base, base + 1, base + n1, base + n1 + 1], -1)
        w = torch.stack([(1 - a) * (1 - b), (1 - a) * b, a * (1 - b), a * b], -1)
        return idx, w
