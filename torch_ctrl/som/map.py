"""Kohonen's self-organising map (thesis section 4.2) for a population of independent maps.

The reference vectors ``m_i`` of ``P`` maps are one tensor ``(P, m, n)``. Map ``i`` of a population
run with seed ``s`` is trained exactly as a population-1 run with seed ``s + i``: its random draws
(initial samples, order of presentation) come from its own ``torch.Generator`` seeded ``s + i``.

- ``winners``: the best match of eq. 4.2;
- ``train_online``: the regression of eq. 4.3, one sample at a time (the rule is sequential in the
  samples; each step updates all nodes of all maps at once);
- ``train_batch``: Kohonen's batch map, ``m_i = sum_j h_{c_j i} x_j / sum_j h_{c_j i}``, all samples
  at once (no loop over samples or nodes);
- ``quantization_error`` (eq. 4.7) and ``topographic_error`` (share of samples whose best and
  second-best nodes are not lattice neighbours).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch

from torch_ctrl.som.data import check_data
from torch_ctrl.som.kernels import Kernel
from torch_ctrl.som.lattice import Lattice
from torch_ctrl.som.projection import principal_components
from torch_ctrl.som.schedules import Schedule


def generators(seed: int, population: int) -> list[torch.Generator]:
    """One CPU generator per map, seeded ``seed + i``."""
    return [torch.Generator().manual_seed(seed + i) for i in range(population)]


@dataclass
class SelfOrganisingMap:
    """``P`` maps on one ``lattice``; ``weights`` holds the reference vectors, ``(P, m, n)``."""

    lattice: Lattice
    weights: torch.Tensor

    def __post_init__(self) -> None:
        if self.weights.dim() != 3 or self.weights.shape[1] != self.lattice.size:
            raise ValueError(f"weights must have shape (P, {self.lattice.size}, n) for a "
                             f"{self.lattice.rows}x{self.lattice.cols} lattice, got "
                             f"{tuple(self.weights.shape)}")

    @property
    def population(self) -> int:
        return self.weights.shape[0]

    @property
    def dim(self) -> int:
        """Dimension ``n`` of the input space."""
        return self.weights.shape[2]

    def check(self, data: torch.Tensor) -> torch.Tensor:
        """``data`` as ``(P, N, n)`` on the map's device and dtype, after the checks of
        ``check_data``."""
        data = check_data(data, self.population, self.dim)
        return data.to(device=self.weights.device, dtype=self.weights.dtype)

    def distances2(self, data: torch.Tensor) -> torch.Tensor:
        """Squared distances ``||x_j - m_i||^2`` of checked ``data (P, N, n)``, ``(P, N, m)``."""
        w = self.weights
        d2 = torch.baddbmm((w * w).sum(-1)[:, None, :], data, w.transpose(1, 2), alpha=-2.0)
        return (d2 + (data * data).sum(-1, keepdim=True)).clamp_min_(0.0)

    def winners(self, data: torch.Tensor) -> torch.Tensor:
        """Eq. 4.2: index ``c`` of the best-matching node of each sample, ``(P, N)``."""
        return self.distances2(self.check(data)).argmin(-1)

    def quantization_error(self, data: torch.Tensor) -> torch.Tensor:
        """Eq. 4.7: mean ``||x_j - m_c||`` over the samples, ``(P,)``."""
        data = self.check(data)
        c = self.distances2(data).argmin(-1)
        best = self.weights.gather(1, c[..., None].expand(-1, -1, self.dim))
        return torch.linalg.vector_norm(data - best, dim=-1).mean(-1)

    def topographic_error(self, data: torch.Tensor) -> torch.Tensor:
        """Share of samples whose two best-matching nodes are not neighbours at lattice distance 1,
        ``(P,)``. Needs at least two nodes."""
        if self.lattice.size < 2:
            raise ValueError("the topographic error needs a lattice of at least 2 nodes")
        data = self.check(data)
        best2 = self.distances2(data).topk(2, dim=-1, largest=False).indices
        adjacent = self.lattice.adjacency(self.weights.device)[best2[..., 0], best2[..., 1]]
        return 1.0 - adjacent.to(self.weights.dtype).mean(-1)


def init_random(lattice: Lattice, data: torch.Tensor,
                gens: Sequence[torch.Generator]) -> SelfOrganisingMap:
    """Reference vectors drawn from the samples of checked ``data (P, N, n)``, map ``i`` with
    ``gens[i]`` (distinct samples where there are enough)."""
    n_samples = data.shape[1]
    picks = [torch.randperm(n_samples, generator=g)[:lattice.size] if n_samples >= lattice.size
             else torch.randint(n_samples, (lattice.size,), generator=g) for g in gens]
    index = torch.stack(picks).to(data.device)
    weights = data.gather(1, index[..., None].expand(-1, -1, data.shape[2]))
    return SelfOrganisingMap(lattice, weights.clone())


def init_pca(lattice: Lattice, data: torch.Tensor) -> SelfOrganisingMap:
    """Reference vectors on the plane of the first two principal components of each learner's data
    ``(P, N, n)``: the lattice, centred and scaled to ``[-1, 1]`` along each axis (its longer axis
    on the first component), times one standard deviation along each component."""
    mean, sigma, vt = principal_components(data)
    k = min(2, vt.shape[1])
    std = sigma[:, :k] / max(data.shape[1] - 1, 1) ** 0.5
    pos = lattice.positions(data.dtype, data.device)
    extent = pos.max(0).values - pos.min(0).values
    coords = (pos - pos.mean(0)) / (extent / 2).clamp_min(1e-12)
    coords = coords[:, torch.argsort(extent, descending=True)][:, :k]
    weights = mean + torch.einsum("mk,pk,pkn->pmn", coords, std, vt[:, :k])
    return SelfOrganisingMap(lattice, weights)


def sample_order(n_samples: int, epochs: int, gens: Sequence[torch.Generator]) -> torch.Tensor:
    """Order of presentation for the online rule: ``epochs`` random permutations of the samples per
    map, ``(P, epochs * n_samples)``."""
    return torch.stack([torch.cat([torch.randperm(n_samples, generator=g) for _ in range(epochs)])
                        for g in gens])


def train_online(som: SelfOrganisingMap, data: torch.Tensor, kernel: Kernel, alpha: Schedule,
                 width: Schedule, order: torch.Tensor, chunk: int = 4096) -> SelfOrganisingMap:
    """Eq. 4.3, ``m_i <- m_i + h_ci(k) (x(k) - m_i)``, with ``x(k) = data[order[:, k]]``.

    ``order (P, T)`` indexes each map's samples (see ``sample_order``); the schedules run over the
    ``T`` steps. Samples are gathered ``chunk`` steps at a time; each step is a handful of tensor
    operations on all nodes of all maps. Updates ``som`` in place and returns it.
    """
    data = som.check(data)
    if order.dim() != 2 or order.shape[0] != som.population:
        raise ValueError(f"order must have shape ({som.population}, T), got {tuple(order.shape)}")
    steps = order.shape[1]
    d2 = som.lattice.distances2(som.weights.dtype, som.weights.device)
    alphas, widths = alpha.values(steps).tolist(), width.values(steps).tolist()
    order = order.to(data.device)
    learners = torch.arange(som.population, device=data.device)[:, None]
    w = som.weights
    for begin in range(0, steps, chunk):
        xs = data[learners, order[:, begin:begin + chunk]][:, :, None, :]
        for k, x in enumerate(xs.unbind(1), start=begin):
            c = torch.linalg.vector_norm(w - x, dim=-1).argmin(-1)
            w.lerp_(x, kernel(d2[c], alphas[k], widths[k])[..., None])
    return som


def train_batch(som: SelfOrganisingMap, data: torch.Tensor, kernel: Kernel, width: Schedule,
                epochs: int) -> SelfOrganisingMap:
    """Kohonen's batch map, ``epochs`` times: with ``c_j`` the winner of sample ``j``,
    ``m_i = sum_j h_{c_j i} x_j / sum_j h_{c_j i}`` (nodes no sample reaches keep their vector).

    One pass is a winner search, a scatter-add of the samples onto their winners and a
    ``(m, m)`` kernel product; no loop over samples or nodes. Updates ``som`` in place.
    """
    data = som.check(data)
    p, n_samples, dim = data.shape
    d2 = som.lattice.distances2(som.weights.dtype, som.weights.device)
    ones = torch.ones(p, n_samples, dtype=data.dtype, device=data.device)
    for sigma in width.values(epochs).tolist():
        c = som.distances2(data).argmin(-1)
        sums = torch.zeros_like(som.weights).scatter_add_(1, c[..., None].expand(-1, -1, dim), data)
        counts = torch.zeros(p, som.lattice.size, dtype=data.dtype,
                             device=data.device).scatter_add_(1, c, ones)
        h = kernel(d2, 1.0, sigma)
        numerator, denominator = h @ sums, counts @ h
        reached = denominator > 0
        som.weights = torch.where(reached[..., None],
                                  numerator / denominator.where(reached, 1.0)[..., None],
                                  som.weights)
    return som
