"""Figures of the docking run: the last 400 s like thesis figures 7.1-7.3, and trial durations
like figure 7.8."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

AXES = ("y", "z")


def lateral_figure(t: np.ndarray, series: dict[str, np.ndarray], ylabel: str,
                   bound: float | None, title: str) -> plt.Figure:
    """Two panels (y, z axis) of the ``series`` (label -> (T, 2)) against time ``t``."""
    fig, axes = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for a, ax in enumerate(axes):
        for label, v in series.items():
            ax.plot(t, v[:, a], lw=0.9, label=label)
        if bound is not None:
            for s in (-bound, bound):
                ax.axhline(s, color="k", ls="--", lw=0.7)
        ax.set_ylabel(f"{AXES[a]}: {ylabel}")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def last_window_figures(t: np.ndarray, traces: dict[str, np.ndarray], error_bound: float,
                        rate_bound: float, learner: int = 0) -> dict[str, plt.Figure]:
    """Figures 7.1 (errors), 7.2 (error rates) and 7.3 (control forces) of one learner.

    ``traces`` maps ``e_real``, ``e_nav``, ``e_rtrans``, their ``*_rate`` and ``force`` to arrays
    (T, P, 2)."""
    pick = {k: v[:, learner] for k, v in traces.items()}
    return {
        "errors": lateral_figure(t, {"e_real": pick["e_real"], "e_nav": pick["e_nav"],
                                     "e_rtrans": pick["e_rtrans"]}, "error (m)", error_bound,
                                 f"Translational position errors, last 400 s (learner {learner})"),
        "rates": lateral_figure(t, {"de_real/dt": pick["e_real_rate"],
                                    "de_nav/dt": pick["e_nav_rate"],
                                    "de_rtrans/dt": pick["e_rtrans_rate"]}, "rate (m/s)",
                                rate_bound, f"Translational velocity errors (learner {learner})"),
        "forces": lateral_figure(t, {"F": pick["force"]}, "force (N)", None,
                                 f"Control forces (learner {learner})"),
    }


def trial_durations_figure(durations: list[list[float]], success_time: float = 400.0
                           ) -> plt.Figure:
    """Duration of each trial against its index, one line per simulation (thesis figure 7.8);
    a trial that reaches ``success_time`` succeeded, a shorter one left the bounds."""
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for i, d in enumerate(durations):
        ax.plot(np.arange(1, len(d) + 1), d, marker=".", lw=0.8, label=f"simulation {i}")
    ax.axhline(success_time, color="k", ls="--", lw=0.7, label="success")
    ax.set_ylim(0, success_time * 1.08)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("trial")
    ax.set_ylabel("duration (s)")
    ax.set_title("Time until trial termination")
    ax.grid(alpha=0.3)
    if 0 < len(durations) <= 8:              # beside the axes: failed trials lie low, and
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0),   # successes high
                  borderaxespad=0.0)
    fig.tight_layout()
    return fig


def value_functions_figure(value, trajectory, value_range: float, points: int = 61
                           ) -> plt.Figure:
    """The value function of each lateral axis (learners 0 and 1, simulation 0) over the
    normalised errors, with the last successful trial (thesis figures 7.6-7.7).

    ``trajectory`` is ``(T, 2 axes, 2)`` normalised ``(e_rtrans, de_rtrans/dt)`` or ``None``."""
    import torch

    g = torch.linspace(-value_range, value_range, points, dtype=torch.float64)
    grid = torch.stack(torch.meshgrid(g, g, indexing="ij"), -1).reshape(-1, 2)
    x = grid.to(next(value.parameters()))[None].expand(value.population, -1, -1)
    with torch.no_grad():
        v = value(x)[..., 0].cpu().numpy()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for a, ax in enumerate(axes):
        im = ax.contourf(g.numpy(), g.numpy(), v[a].reshape(points, points).T, levels=30,
                         cmap="viridis")
        fig.colorbar(im, ax=ax, label="V")
        ax.add_patch(plt.Rectangle((-1, -1), 2, 2, fill=False, ls="--", lw=0.8, color="w"))
        if trajectory is not None and len(trajectory):
            tr = trajectory[:, a].numpy()
            ax.plot(tr[:, 0], tr[:, 1], color="r", lw=0.8, label="last successful trial")
            ax.plot(*tr[0], "o", color="w", ms=5, label="start")
            ax.plot(*tr[-1], "s", color="r", ms=5, label="end")
            ax.legend(fontsize=7, loc="upper right")
        ax.set_xlim(-value_range, value_range)
        ax.set_ylim(-value_range, value_range)
        ax.set_xlabel("e_rtrans / 0.3 m")
        ax.set_ylabel("(de_rtrans/dt) / 0.03 m/s")
        ax.set_title(f"{AXES[a]} axis value function (simulation 0)")
    fig.tight_layout()
    return fig
