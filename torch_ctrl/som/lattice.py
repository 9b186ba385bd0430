"""The map's lattice of nodes (thesis section 4.2): rectangular or hexagonal.

Node ``i`` sits at position ``r_i`` in the plane; the neighbourhood kernel (eq. 4.4) is a function
of the lattice distance ``||r_c - r_i||``. Nodes are numbered row by row,
``i = row * cols + col``. On the hexagonal lattice odd rows are shifted by half a spacing and rows
are ``sqrt(3)/2`` apart, so that every inner node has six neighbours at distance 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

LATTICES = ("hexagonal", "rectangular")


@dataclass(frozen=True)
class Lattice:
    """A ``rows x cols`` lattice of kind ``hexagonal`` or ``rectangular``."""

    rows: int
    cols: int
    kind: str = "hexagonal"

    def __post_init__(self) -> None:
        for name in ("rows", "cols"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"lattice {name}={value!r} is invalid: must be an integer >= 1 "
                                 "(a lattice of zero size has no nodes)")
        if self.kind not in LATTICES:
            raise ValueError(f"lattice kind={self.kind!r} is invalid: must be one of "
                             f"{list(LATTICES)}")

    @property
    def size(self) -> int:
        """Number of nodes ``m``."""
        return self.rows * self.cols

    def positions(self, dtype: torch.dtype = torch.float64,
                  device: torch.device | str = "cpu") -> torch.Tensor:
        """Node positions ``r_i`` in the plane, shape ``(m, 2)`` as ``(x, y)``."""
        row, col = torch.meshgrid(torch.arange(self.rows, dtype=torch.float64),
                                  torch.arange(self.cols, dtype=torch.float64), indexing="ij")
        x, y = col.reshape(-1), row.reshape(-1)
        if self.kind == "hexagonal":
            x = x + 0.5 * (y % 2)
            y = y * (math.sqrt(3) / 2)
        return torch.stack((x, y), dim=1).to(dtype=dtype, device=device)

    def distances2(self, dtype: torch.dtype = torch.float64,
                   device: torch.device | str = "cpu") -> torch.Tensor:
        """Squared lattice distances ``||r_c - r_i||^2``, shape ``(m, m)``."""
        r = self.positions(torch.float64)
        d2 = ((r[:, None, :] - r[None, :, :]) ** 2).sum(-1)
        return d2.to(dtype=dtype, device=device)

    def adjacency(self, device: torch.device | str = "cpu") -> torch.Tensor:
        """``(m, m)`` bool: nodes at lattice distance 1 (four on the rectangular lattice, six on
        the hexagonal one). Used by the topographic error."""
        d2 = self.distances2(torch.float64)
        return ((d2 - 1.0).abs() < 1e-9).to(device)
