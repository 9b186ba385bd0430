"""Figures of the self-organising map on its principal-component plane (thesis figures 4.1-4.5)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import torch

from torch_ctrl.som.views import ProjectedView


def projection_figure(view: ProjectedView, title: str, value_label: str = "V") -> plt.Figure:
    """Samples (dots) and reference vectors (large markers joined along lattice neighbours) on the
    plane of the first two principal components, the value function behind them when the view has
    one; the title gives the variance kept (eq. 4.12) and the background's shift from the samples'
    values (section 4.4)."""
    fig, ax = plt.subplots(figsize=(6.0, 4.8))
    scales = [v for v in (view.point_values, view.unit_values) if v is not None]
    if view.background is not None:
        drawn = view.background[2]
        scales.append(drawn[~drawn.isnan()])   # a spline background is NaN far from the data
    vmin = min(float(v.min()) for v in scales) if scales else None
    vmax = max(float(v.max()) for v in scales) if scales else None
    mappable = None
    if view.background is not None:
        gx, gy, v = (t.numpy() for t in view.background)
        mappable = ax.contourf(gx, gy, v, levels=20, cmap="viridis", vmin=vmin, vmax=vmax,
                               alpha=0.8)
    data = view.data.numpy()
    if view.point_values is None:
        ax.scatter(data[:, 0], data[:, 1], s=6, c="0.4", alpha=0.6, label="data")
    else:
        mappable = ax.scatter(data[:, 0], data[:, 1], s=8, c=view.point_values.numpy(),
                              cmap="viridis", vmin=vmin, vmax=vmax, edgecolors="none",
                              label="data")
    units = view.units.numpy()
    i, j = torch.nonzero(torch.triu(view.lattice.adjacency()), as_tuple=True)
    for a, b in zip(i.tolist(), j.tolist()):
        ax.plot(units[[a, b], 0], units[[a, b], 1], color="k", lw=1.0)
    colour = ({"c": "red"} if view.unit_values is None else
              {"c": view.unit_values.numpy(), "cmap": "viridis", "vmin": vmin, "vmax": vmax})
    ax.scatter(units[:, 0], units[:, 1], s=90, marker="o", edgecolors="k", linewidths=1.5,
               label="reference vectors", zorder=3, **colour)
    if mappable is not None:
        fig.colorbar(mappable, ax=ax, label=value_label)
    ax.set_xlabel("principal component 1")
    ax.set_ylabel("principal component 2")
    shift = ("" if view.background_shift is None
             else f", background shift RMS {view.background_shift:.3g}")
    ax.set_title(f"{title}\nvariance kept {100 * view.projection.variance_kept:.1f}%{shift}",
                 fontsize=10)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return fig
