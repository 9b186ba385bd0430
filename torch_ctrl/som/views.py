"""What a chapter-4 figure shows, computed from a trained map (sections 4.3-4.4): the data and the
reference vectors on the visualisation plane, optional colours per point, and optionally the value
function drawn on the plane behind them."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import torch

from torch_ctrl.som.lattice import Lattice
from torch_ctrl.som.map import SelfOrganisingMap
from torch_ctrl.som.projection import Projection, fit_projection, plane_grid, value_on_plane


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


def project_map(som: SelfOrganisingMap, vectors: torch.Tensor, learner: int = 0,
                value: Callable[[torch.Tensor], torch.Tensor] | None = None,
                state_dim: int | None = None, point_values: torch.Tensor | None = None,
                value_column: int | None = None, quantised: bool = False,
                resolution: int = 60) -> ProjectedView:
    """The view of map ``learner`` of ``som`` trained on ``vectors (N, n)``.

    ``value``: draw ``V(x_hp)`` behind the points (section 4.4; ``state_dim`` picks the state part
    of ``x_hp``). ``value_column``: the column of the vectors holding ``V`` or ``Q`` (eq. 4.13); the
    nodes are coloured by theirs. ``quantised``: colour each sample by its winner's value
    (figure 4.2) instead of ``point_values``.
    """
    weights = som.weights[learner].detach().cpu().to(torch.float64)
    vectors = vectors.detach().cpu().to(torch.float64)
    single = SelfOrganisingMap(som.lattice, weights[None])
    projection = fit_projection(weights)
    data_vp, units_vp = projection.project(vectors), projection.project(weights)
    unit_values = None if value_column is None else weights[:, value_column]
    if quantised:
        if unit_values is None:
            raise ValueError("a quantised view needs the value_column of the reference vectors")
        point_values = unit_values[single.winners(vectors)[0]]
    background = None
    if value is not None:
        gx, gy = plane_grid(torch.cat((data_vp, units_vp)), resolution)
        background = (gx, gy, value_on_plane(projection, value, gx, gy, state_dim))
    return ProjectedView(som.lattice, projection, data_vp, units_vp, point_values, unit_values,
                         background)
