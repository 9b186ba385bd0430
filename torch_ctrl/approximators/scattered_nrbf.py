"""Normalised RBF network with freely placed centres (thesis appendix B; "dynamic clustering", end
of section 4.3).

Learner ``p`` has ``I = rows * cols`` centres ``c_pi`` anywhere in the state space and diagonal
widths ``sigma_pij``; the output is ``y = sum_i w_i Phi_i / sum_k Phi_k`` with
``Phi_i = exp(-r_i^2 / 2)`` and ``r_i^2 = sum_j (x_j - c_ij)^2 / sigma_ij^2`` (B.7-B.10, with the
per-basis norm ``Sigma_i`` of B.9). Without a grid the Gaussian no longer factorises (section 5.3):
the network evaluates all ``I`` distances per input. The normalisation is a softmax of
``-r^2 / 2`` over the centres, so inputs far from every centre never give 0/0. Periodic
dimensions measure the shortest angular distance (section 5.4).

Widths follow the centres. With ``s_j`` the spacing of dimension ``j`` on the initial lattice (as
``NRBF``: ``(high - low) / count`` if periodic, ``(high - low) / (count - 1)`` otherwise) and
``d_i`` the mean distance from centre ``i`` to its two nearest centres, measured in units of
``s`` (angles by the shortest way round), ``sigma_ij = width_j * s_j * d_i`` (``width_rule:
local``), or with ``d_i`` replaced by its mean over the centres (``shared``, the identical norm of
B.5). On the initial lattice every ``d_i = 1``, so the network starts equal to
``NRBF(counts=[rows, cols], width=width)``: a coarse grid.

``place(centres, states)`` moves the centres (a self-organising map chooses them, see
``torch_ctrl.som.placement``) and re-fits the weights so that the represented function changes as
little as possible.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import torch
from torch import nn

from torch_ctrl.approximators.base import (Approximator, as_per_dim, uniform_per_learner_,
                                          wrap_angle)

WIDTH_RULES = ("local", "shared")
MIN_SPACING = 1e-3   # floor of d_i (in spacings), so that coinciding centres keep a width


class ScatteredNRBF(Approximator):
    """NRBF network of ``rows * cols`` movable centres per learner over a 2-D state.

    Args:
        population: number of independent learners ``P``.
        low, high: the state box; the initial lattice spans it as ``NRBF``'s grid does.
        rows, cols: the lattice of centres (``rows`` along state dimension 0, ``cols`` along 1;
            centre ``i = row * cols + col``, the node numbering of ``torch_ctrl.som.Lattice``).
        out_dim: number of outputs.
        periodic: per dimension, whether it is an angle of period ``high - low``.
        width: ``sigma`` as a multiple of the local centre spacing (scalar or per dimension).
        width_rule: ``local`` (per centre, B.9) or ``shared`` (one norm per learner, B.5).
        init_scale: weights start uniform in ``[-init_scale, init_scale]`` (0: zero).
        ridge: regularisation of the least-squares re-fit in ``place`` (relative, see there).
        placement: the config node of the SOM placement (``every``, ``som``, ...). The network does
            not use it; it is accepted so the config group instantiates as is, and
            ``torch_ctrl.som.placement.callbacks_for`` reads it from the config.
    """

    def __init__(self, population: int, low: Sequence[float], high: Sequence[float], rows: int,
                 cols: int, out_dim: int = 1, periodic: Sequence[bool] | None = None,
                 width: float | Sequence[float] = 1.0, width_rule: str = "local",
                 init_scale: float = 0.0, ridge: float = 1e-3,
                 placement: Mapping | None = None) -> None:
        super().__init__()
        n = 2
        low, high = as_per_dim(low, n, "low"), as_per_dim(high, n, "high")
        widths = as_per_dim(width, n, "width")
        self.periodic = tuple(bool(p) for p in (periodic or [False] * n))
        if len(self.periodic) != n:
            raise ValueError(f"periodic must have {n} entries, got {len(self.periodic)}")
        if width_rule not in WIDTH_RULES:
            raise ValueError(f"width_rule must be one of {list(WIDTH_RULES)}, got {width_rule!r}")
        if not ridge > 0 or not init_scale >= 0:
            raise ValueError(f"need ridge > 0 and init_scale >= 0, got ridge={ridge}, "
                             f"init_scale={init_scale}")
        self.population, self.in_dim, self.out_dim = population, n, out_dim
        self.rows, self.cols = int(rows), int(cols)
        self.width_rule, self.init_scale, self.ridge = width_rule, float(init_scale), float(ridge)
        self.low, self.high = tuple(low), tuple(high)
        self.periods = tuple(hi - lo for hi, lo in zip(high, low))
        spacings = []
        for j, (lo, hi, c, per, wf) in enumerate(zip(low, high, (self.rows, self.cols),
                                                      self.periodic, widths)):
            if c < 2 or not hi > lo or not wf > 0:
                raise ValueError(f"ScatteredNRBF dimension {j}: need high > low, width > 0 and at "
                                 f"least 2 centres; got low={lo}, high={hi}, count={c}, "
                                 f"width={wf}")
            spacings.append((hi - lo) / c if per else (hi - lo) / (c - 1))
        self.register_buffer("spacing", torch.tensor(spacings, dtype=torch.float64))
        grid = self.lattice_points()
        self.register_buffer("width", torch.tensor(widths, dtype=torch.float64))
        self.register_buffer("centres", grid.expand(population, -1, -1).clone())
        self.register_buffer("sigmas", torch.zeros(population, grid.shape[0], n,
                                                   dtype=torch.float64))
        self.weight = nn.Parameter(torch.zeros(population, grid.shape[0], out_dim,
                                               dtype=torch.float64))
        self.sigmas.copy_(self.widths_for(self.centres))

    @property
    def num_basis(self) -> int:
        return self.rows * self.cols

    def lattice_points(self) -> torch.Tensor:
        """The initial lattice spread evenly over the box, ``(I, 2)`` (the grid of ``NRBF``)."""
        axes = [torch.arange(c, dtype=self.spacing.dtype, device=self.spacing.device)
                * self.spacing[j] + self.low[j] for j, c in enumerate((self.rows, self.cols))]
        return torch.stack(torch.meshgrid(*axes, indexing="ij"), dim=-1).reshape(-1, self.in_dim)

    def reset_parameters(self, generators: Sequence[torch.Generator]) -> None:
        with torch.no_grad():
            self.weight.zero_()
        if self.init_scale > 0:
            uniform_per_learner_(self.weight, generators, self.init_scale)

    def _offset(self, a: torch.Tensor, b: torch.Tensor, j: int) -> torch.Tensor:
        """``a - b`` of dimension-``j`` coordinates (broadcast), angles by the shortest way round
        (section 5.4)."""
        d = a - b
        if self.periodic[j]:
            scale = 2 * math.pi / self.periods[j]
            d = wrap_angle(d * scale) / scale
        return d

    def distance(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """Distance between points ``a`` and ``b`` (``(..., 2)``, broadcast) in initial lattice
        spacings, angles by the shortest way round."""
        return sum((self._offset(a[..., j], b[..., j], j) / self.spacing[j]) ** 2
                   for j in range(self.in_dim)).sqrt()

    def widths_for(self, centres: torch.Tensor) -> torch.Tensor:
        """Widths ``sigma_ij = width_j s_j d_i`` of learner centres ``(P, I, n)``: ``(P, I, n)``.

        ``d_i``: mean distance (in spacings ``s``) from centre ``i`` to its two nearest centres, or
        its mean over ``i`` for ``width_rule == "shared"``; at least ``MIN_SPACING``."""
        dist = self.distance(centres[:, :, None, :], centres[:, None, :, :])   # (P, I, I)
        dist = dist + torch.diag(torch.full((dist.shape[-1],), math.inf, dtype=dist.dtype,
                                            device=dist.device))
        d = dist.topk(2, dim=-1, largest=False).values.mean(-1).clamp_min(MIN_SPACING)
        if self.width_rule == "shared":
            d = d.mean(-1, keepdim=True).expand_as(d)
        return d[..., None] * (self.width * self.spacing)

    def features(self, x: torch.Tensor) -> torch.Tensor:
        """Normalised activations ``Phi~_i(x)`` (B.9) of shape ``(P, B, I)``, as a softmax over
        the centres of ``-r_i^2 / 2`` (B.7, B.10)."""
        self.check_input(x)
        return self._features(x, self.centres, self.sigmas)

    def _features(self, x: torch.Tensor, centres: torch.Tensor,
                  sigmas: torch.Tensor) -> torch.Tensor:
        """``features`` of ``K`` learners' ``centres`` and ``sigmas`` (``(K, I, 2)``) at
        ``x (K, B, 2)``."""
        r2 = 0
        for j in range(self.in_dim):
            d = self._offset(x[:, :, None, j], centres[:, None, :, j], j)
            r2 = r2 + (d / sigmas[:, None, :, j]) ** 2
        return torch.softmax(-0.5 * r2, dim=-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``y = sum_i w_i Phi~_i(x)`` (B.8): ``(P, B, 2) -> (P, B, out_dim)``."""
        return torch.bmm(self.features(x), self.weight)

    def place(self, centres: torch.Tensor, states: torch.Tensor | None = None,
              mask: torch.Tensor | None = None) -> torch.Tensor:
        """Move learner ``p``'s centres to ``centres[p]`` (``(P, I, 2)``; angles may be unwrapped)
        and re-fit the weights so the function ``f`` the network represented changes as little as
        possible. Returns each learner's RMS change of the function on the fit points, ``(P,)``.

        The fit points are the new centres and the ``states (P, N, 2)`` (the visited states); the
        new weights minimise ``sum_points (f_new - f)^2 + lambda sum_i (w_i - w0_i)^2`` with
        ``lambda = ridge * trace(Phi^T Phi) / I`` and the prior ``w0_i = w_i + f(c_i') - f(c_i)``:
        basis ``i``'s old weight carried along the change of ``f`` from its old centre ``c_i`` to
        its new one ``c_i'``. The ridge settles the directions the fit points do not determine;
        centres that do not move keep their weights exactly. Widths follow the new centres (see
        the module docstring). Parameters are updated in place
        (``.data.copy_``), so learners holding them keep working; their eligibility traces belong
        to the old centres, and the caller decides what to do with them (``SOMPlacement`` zeroes
        them). With ``mask (P,)`` only those learners are placed (and computed); the others'
        parameters are not touched, so a learner can be placed at its own trial's end; their
        entries of the returned RMS are 0.
        """
        expected = (self.population, self.num_basis, self.in_dim)
        if tuple(centres.shape) != expected:
            raise ValueError(f"centres must have shape {expected}, got {tuple(centres.shape)}")
        if not bool(torch.isfinite(centres).all()):
            raise ValueError("centres contain NaN or infinite values")
        idx = (torch.arange(self.population, device=self.centres.device) if mask is None
               else mask.to(self.centres.device).nonzero().flatten())
        with torch.no_grad():
            centres = centres.to(self.centres)[idx]
            c_old, s_old, w_old = self.centres[idx], self.sigmas[idx], self.weight[idx]
            points = (centres if states is None
                      else torch.cat([centres, states.to(centres)[idx]], 1))
            target = torch.bmm(self._features(points, c_old, s_old), w_old)   # (K, M, out)
            prior = w_old + target[:, :self.num_basis] - torch.bmm(
                self._features(c_old, c_old, s_old), w_old)
            wrapped = centres.clone()
            for j, per in enumerate(self.periodic):
                if per:
                    wrapped[..., j] = torch.remainder(centres[..., j] - self.low[j],
                                                      self.periods[j]) + self.low[j]
            sigmas = self.widths_for(wrapped)
            phi = self._features(points, wrapped, sigmas)                     # (K, M, I)
            gram = phi.transpose(1, 2) @ phi
            lam = self.ridge * gram.diagonal(dim1=1, dim2=2).mean(-1)
            eye = torch.eye(self.num_basis, dtype=gram.dtype, device=gram.device)
            rhs = phi.transpose(1, 2) @ target + lam[:, None, None] * prior
            weights = torch.linalg.solve(gram + lam[:, None, None] * eye, rhs)
            self.centres[idx] = wrapped
            self.sigmas[idx] = sigmas
            self.weight.data[idx] = weights
            rms = torch.zeros(self.population, dtype=weights.dtype, device=weights.device)
            rms[idx] = ((phi @ weights - target) ** 2).mean((1, 2)).sqrt()
            return rms
