"""The spline correction of thesis section 4.4: the value drawn behind a projection interpolated
between the projected data points with a thin-plate spline.

Lifting a plane point to the hyperplane and evaluating ``V`` there (section 4.4's algorithm)
gives a background that "does not coincide" with the values of the projected points themselves
(an "information shift", lower right of figure 4.2); the thesis proposes "interpolating the value
function between the transformed data points using splines". ``fit_spline`` does that in 2-D: a
smoothing thin-plate spline ``s(x) = sum_i w_i phi(|x - x_i|) + c_0 + c^T x`` with
``phi(r) = r^2 log r`` through the points ``(x_i, V_i)``, in coordinates scaled by the points'
bounding box so that ``smoothing`` is dimensionless.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


def _kernel(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``phi(|a_i - b_j|) = r^2 log r`` for ``a (N, 2)``, ``b (M, 2)`` (0 at ``r = 0``)."""
    r2 = torch.cdist(a, b).square()
    return torch.where(r2 > 0, 0.5 * r2 * torch.log(r2.clamp_min(1e-300)), torch.zeros_like(r2))


def _affine(x: torch.Tensor) -> torch.Tensor:
    return torch.cat((torch.ones_like(x[:, :1]), x), dim=1)


@dataclass(frozen=True)
class ThinPlateSpline:
    """A fitted spline: evaluate with ``spline(points (M, 2)) -> (M,)``."""

    low: torch.Tensor       # (2,) corner of the points' bounding box
    scale: torch.Tensor     # (2,) its sides (coordinates are divided by them)
    centres: torch.Tensor   # (N, 2) the scaled data points
    weights: torch.Tensor   # (N,) w_i
    affine: torch.Tensor    # (3,) c_0, c

    def __call__(self, points: torch.Tensor) -> torch.Tensor:
        x = (points.to(self.centres.dtype) - self.low) / self.scale
        return _kernel(x, self.centres) @ self.weights + _affine(x) @ self.affine


def fit_spline(points: torch.Tensor, values: torch.Tensor, smoothing: float) -> ThinPlateSpline:
    """The smoothing thin-plate spline through ``values (N,)`` at ``points (N, 2)``.

    Solves ``[[K + smoothing I, P], [P^T, 0]] [w; c] = [V; 0]`` (``K_ij = phi(|x_i - x_j|)``,
    ``P = [1, x]``); ``smoothing > 0`` trades exactness for smoothness and keeps the system
    regular when points repeat (a pendulum balancing at the top visits one state many times).
    """
    if smoothing <= 0:
        raise ValueError(f"smoothing must be > 0, got {smoothing}")
    points, values = points.to(torch.float64), values.to(torch.float64).reshape(-1)
    low = points.min(0).values
    scale = (points.max(0).values - low).clamp_min(1e-12)
    x = (points - low) / scale
    n = x.shape[0]
    p = _affine(x)
    system = torch.zeros(n + 3, n + 3, dtype=torch.float64, device=x.device)
    system[:n, :n] = _kernel(x, x) + smoothing * torch.eye(n, dtype=torch.float64,
                                                           device=x.device)
    system[:n, n:], system[n:, :n] = p, p.T
    rhs = torch.cat((values, values.new_zeros(3)))
    solution = torch.linalg.solve(system, rhs)
    return ThinPlateSpline(low, scale, x, solution[:n], solution[n:])
