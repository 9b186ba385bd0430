"""What a chapter-4 figure shows, computed from a trained map (sections 4.3-4.4): the data and the
reference vectors on the visualisation plane, optional colours per point, and optionally the value
function drawn on the plane behind them.

Two choices the end of section 4.4 proposes: the principal components of the data points instead
of the map's weights (``basis="data"``), and the background interpolated between the projected
data points with a spline instead of ``V`` at the lifted plane point (``background="spline"``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from torch_ctrl.som.lattice import Lattice
from torch_ctrl.som.map import SelfOrganisingMap
from torch_ctrl.som.projection import Projection, fit_projection, plane_grid, value_on_plane
from torch_ctrl.som.spline import fit_spline

BASES = ("weights", "data")
BACKGROUNDS = ("lift", "spline")
SPLINE_REACH = 0.1
"""A spline background is drawn only within this share of the plane's diagonal of a projected
sample: farther away it would be an extrapolation, not an interpolation between the samples."""


@dataclass(frozen=True)
class ProjectedView:
    """Everything ``torch_ctrl.viz.som.projection_figure`` draws (tensors on the CPU)."""

    lattice: Lattice
    projection: Projection
    data: torch.Tensor                      # (N, 2) projected samples
    units: torch.Tensor                     # (m, 2) projected reference vectors
    point_values: torch.Tensor | None       # (N,) colour of each sample
    unit_values: torch.Tensor | None        # (m,) colour of each node
    background: tuple[torch.Tensor, torch.Tensor, torch.Tensor] | None  # gx, gy, V on the plane
    background_shift: float | None          # RMS of background - V(x_i) at the projected samples


def project_map(som: SelfOrganisingMap, vectors: torch.Tensor, learner: int = 0,
                value: Callable[[torch.Tensor], torch.Tensor] | None = None,
                state_dim: int | None = None, point_values: torch.Tensor | None = None,
                value_column: int | None = None, quantised: bool = False,
                resolution: int = 60, basis: str = "weights", background: str = "lift",
                smoothing: float = 1e-3) -> ProjectedView:
    """The view of map ``learner`` of ``som`` trained on ``vectors (N, n)``.

    ``value``: draw a value function behind the points, ``V(x_hp)`` at the lifted plane point
    (``background="lift"``, the algorithm of section 4.4; ``state_dim`` picks the state part of
    ``x_hp``) or the thin-plate spline through ``V(x_i)`` at the projected samples
    (``"spline"``, section 4.4's proposed correction, ``smoothing`` as in ``fit_spline``; NaN,
    not drawn, beyond ``SPLINE_REACH`` of the samples);
    ``background_shift`` is the RMS gap between the background under each sample and ``V(x_i)``
    (section 4.4's "information shift"). ``basis``: the principal components of the reference
    vectors (``"weights"``, eq. 4.8) or of the samples (``"data"``, end of section 4.4).
    ``value_column``: the column of the vectors holding ``V`` or ``Q`` (eq. 4.13); the nodes are
    coloured by theirs. ``quantised``: colour each sample by its winner's value (figure 4.2)
    instead of ``point_values``.
    """
    if basis not in BASES:
        raise ValueError(f"basis must be one of {list(BASES)}, got {basis!r}")
    if background not in BACKGROUNDS:
        raise ValueError(f"background must be one of {list(BACKGROUNDS)}, got {background!r}")
    weights = som.weights[learner].detach().cpu().to(torch.float64)
    vectors = vectors.detach().cpu().to(torch.float64)
    single = SelfOrganisingMap(som.lattice, weights[None])
    projection = fit_projection(weights if basis == "weights" else vectors)
    data_vp, units_vp = projection.project(vectors), projection.project(weights)
    unit_values = None if value_column is None else weights[:, value_column]
    if quantised:
        if unit_values is None:
            raise ValueError("a quantised view needs the value_column of the reference vectors")
        point_values = unit_values[single.winners(vectors)[0]]
    drawn, shift = None, None
    if value is not None:
        gx, gy = plane_grid(torch.cat((data_vp, units_vp)), resolution)
        own = value(vectors if state_dim is None else vectors[:, :state_dim]).double()
        if background == "lift":
            drawn = (gx, gy, value_on_plane(projection, value, gx, gy, state_dim))
            lifted = projection.lift(data_vp)
            under = value(lifted if state_dim is None else lifted[:, :state_dim]).double()
        else:
            spline = fit_spline(data_vp, own, smoothing)
            plane = torch.stack((gx.reshape(-1), gy.reshape(-1)), 1).to(data_vp.dtype)
            diagonal = float((plane.max(0).values - plane.min(0).values).norm())
            near = torch.cdist(plane, data_vp).min(1).values <= SPLINE_REACH * diagonal
            drawn = (gx, gy, torch.where(near, spline(plane), torch.nan).reshape(gx.shape))
            under = spline(data_vp)
        shift = float((under - own).square().mean().sqrt())
    return ProjectedView(som.lattice, projection, data_vp, units_vp, point_values, unit_values,
                         drawn, shift)
