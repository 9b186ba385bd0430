"""Figures of fitted value iteration (docs/fvi.md): the held rate per iteration, and a value
beside a reference value (the grid solution of the HJB) over the same plane."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.ticker import MaxNLocator


def held_rate(held: torch.Tensor) -> plt.Figure:
    """The fraction of learners whose greedy test holds, per iteration (``held``: ``(P, K)``,
    1 held, 0 not, NaN not tested)."""
    h = held.double().cpu()
    k = np.arange(1, h.shape[1] + 1)
    tested = ~torch.isnan(h).all(0)
    fig, ax = plt.subplots(figsize=(6.4, 3.2), layout="constrained")
    ax.plot(k[tested.numpy()], h[:, tested].nanmean(0).numpy(), "o-", ms=3,
            label=f"{h.shape[0]} learners")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set(xlim=(0.5, len(k) + 0.5), ylim=(-0.02, 1.02), xlabel="iteration",
           ylabel="held rate", title="greedy tests that hold, per iteration")
    ax.legend(fontsize=8, loc="lower right")
    return fig


def beside(a: np.ndarray, b: np.ndarray, extent: tuple[float, ...],
           labels: tuple[str, str], titles: tuple[str, str]) -> plt.Figure:
    """Two values over one plane, one colour scale: ``a`` and ``b`` (``(n0, n1)``, first
    axis along x), and their difference."""
    lo, hi = float(min(a.min(), b.min())), float(max(a.max(), b.max()))
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), layout="constrained")
    for ax, v, title in zip(axes[:2], (a, b), titles):
        im = ax.imshow(v.T, origin="lower", extent=extent, aspect="auto", vmin=lo, vmax=hi,
                       cmap="viridis")
        ax.set(xlabel=labels[0], ylabel=labels[1], title=title)
    fig.colorbar(im, ax=axes[:2], label="V")
    diff = a - b
    m = float(np.abs(diff).max())
    im = axes[2].imshow(diff.T, origin="lower", extent=extent, aspect="auto", vmin=-m, vmax=m,
                        cmap="RdBu")
    axes[2].set(xlabel=labels[0], ylabel=labels[1], title=f"{titles[0]} - {titles[1]}")
    fig.colorbar(im, ax=axes[2], label="difference")
    return fig
