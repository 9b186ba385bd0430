"""Topology-preserving projection of the map and the data (thesis sections 4.3-4.4).

The (centred) reference vectors are decomposed as ``M = U Sigma V^T`` (eq. 4.8); the first two
principal components ``v_1, v_2`` span the hyperplane onto which reference vectors and data are
projected orthogonally (eq. 4.10) and mapped to the visualisation plane (eq. 4.11); eq. 4.12 gives
the share of variance kept. A point ``x_vp`` of the visualisation plane is lifted back to
``x_hp = mean + x_vp,1 v_1 + x_vp,2 v_2`` to draw the value function behind the projection (4.4).

The thesis decomposes ``M`` itself; we centre it first (subtract the mean reference vector), which
is what principal component analysis means and what keeps 100% of the variance of data lying in
any 2-D affine plane. The mean is added back when lifting.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch


def principal_components(points: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Mean, singular values and right singular vectors of the centred ``points`` (eq. 4.8).

    ``points`` is ``(..., N, n)``; returns ``mean (..., 1, n)``, ``sigma (..., r)`` in decreasing
    order (eq. 4.9) and ``V^T (..., r, n)`` with ``r = min(N, n)``. Each ``v_j`` is signed so that
    its largest-magnitude component is positive (the SVD leaves the sign free), which makes maps
    and figures reproducible.
    """
    mean = points.mean(-2, keepdim=True)
    _, sigma, vt = torch.linalg.svd(points - mean, full_matrices=False)
    pivot = vt.gather(-1, vt.abs().argmax(-1, keepdim=True))
    sign = torch.where(pivot < 0, -1.0, 1.0).to(vt.dtype)
    return mean, sigma, vt * sign


@dataclass(frozen=True)
class Projection:
    """The hyperplane of the first two principal components of a set of reference vectors."""

    mean: torch.Tensor          # (n,)
    components: torch.Tensor    # (2, n): v_1, v_2 as rows
    singular_values: torch.Tensor  # (r,): sigma_1 >= ... >= sigma_r

    @property
    def variance_kept(self) -> float:
        """Eq. 4.12: ``(sigma_1^2 + sigma_2^2) / sum_j sigma_j^2`` (1.0 when all variance is
        kept; a set without spread also counts as fully kept)."""
        s2 = self.singular_values.double() ** 2
        total = float(s2.sum())
        return 1.0 if total == 0.0 else float(s2[:2].sum()) / total

    def project(self, points: torch.Tensor) -> torch.Tensor:
        """Eqs. 4.10-4.11: ``points (N, n)`` on the visualisation plane, ``(N, 2)``."""
        if points.shape[-1] != self.mean.shape[-1]:
            raise ValueError(f"points have dimension {points.shape[-1]} but the projection was "
                             f"fitted in dimension {self.mean.shape[-1]}")
        return (points.to(self.mean.dtype) - self.mean) @ self.components.T

    def lift(self, plane_points: torch.Tensor) -> torch.Tensor:
        """Section 4.4: the hyperplane point ``x_hp`` of each ``x_vp (N, 2)``, ``(N, n)``."""
        return self.mean + plane_points.to(self.mean.dtype) @ self.components


def fit_projection(reference_vectors: torch.Tensor) -> Projection:
    """Fit the projection to ``reference_vectors (m, n)`` (or to data: the thesis notes the same
    view can be had by PCA on the samples). With ``n == 1`` the second axis is zero."""
    if reference_vectors.dim() != 2 or reference_vectors.shape[0] == 0:
        raise ValueError(f"reference vectors must have shape (m, n) with m >= 1, got "
                         f"{tuple(reference_vectors.shape)}")
    mean, sigma, vt = principal_components(reference_vectors)
    components = torch.zeros(2, vt.shape[-1], dtype=vt.dtype, device=vt.device)
    k = min(2, vt.shape[0])
    components[:k] = vt[:k]
    return Projection(mean=mean[0], components=components, singular_values=sigma)


def plane_grid(plane_points: torch.Tensor, resolution: int = 60,
               margin: float = 0.1) -> tuple[torch.Tensor, torch.Tensor]:
    """A ``resolution x resolution`` grid over the bounding box of ``plane_points (N, 2)``,
    widened by ``margin`` (share of each side); returns ``gx, gy``, each
    ``(resolution, resolution)``."""
    low, high = plane_points.min(0).values, plane_points.max(0).values
    pad = (high - low).clamp_min(1e-9) * margin
    low, high = low - pad, high + pad
    gx, gy = torch.meshgrid(torch.linspace(float(low[0]), float(high[0]), resolution),
                            torch.linspace(float(low[1]), float(high[1]), resolution),
                            indexing="xy")
    return gx, gy


def value_on_plane(projection: Projection, value: Callable[[torch.Tensor], torch.Tensor],
                   gx: torch.Tensor, gy: torch.Tensor,
                   state_dim: int | None = None) -> torch.Tensor:
    """Section 4.4: ``V_hp(x_vp) = V(x_hp)`` on the grid ``gx, gy``.

    ``value`` takes states ``(N, state_dim)``; when the map lives in a larger space (state-value
    or state-action vectors, eq. 4.13) only the first ``state_dim`` coordinates of ``x_hp`` are the
    state. Returns a tensor shaped like ``gx``.
    """
    plane = torch.stack((gx.reshape(-1), gy.reshape(-1)), dim=1)
    lifted = projection.lift(plane)
    states = lifted if state_dim is None else lifted[:, :state_dim]
    return value(states).reshape(gx.shape)


def state_action_vectors(states: torch.Tensor, actions: torch.Tensor | None = None,
                         values: torch.Tensor | None = None) -> torch.Tensor:
    """Eq. 4.13: ``p_i = [x_i; u_i; Q(x_i, u_i)]`` as rows, the action and value columns optional
    (``[x; V(x)]`` is the state-value space of figures 4.2-4.3)."""
    parts = [states]
    if actions is not None:
        parts.append(actions.reshape(states.shape[0], -1))
    if values is not None:
        parts.append(values.reshape(states.shape[0], 1))
    return torch.cat([p.to(states.dtype) for p in parts], dim=1)
