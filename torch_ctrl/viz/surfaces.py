"""3-D surfaces of the thesis: the pendulum's learned value in perspective (figure 5.3, as the
text of section 5.2 numbers it) and the docking rewards over ``(e, de/dt)`` (figures 7.4-7.5,
eqs. 7.4-7.6).

``reward_grid`` and ``value_grid`` compute what is drawn; ``surface_figure`` draws any such grid,
so a test can check the numbers the figures show.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from torch_ctrl.approximators import Approximator  # noqa: E402
from torch_ctrl.systems.docking.rewards import REWARDS  # noqa: E402
from torch_ctrl.viz.plant import labels, plane_values, value_dims  # noqa: E402

Grid = tuple[torch.Tensor, torch.Tensor, torch.Tensor]
EQUATIONS = {"linear": "7.4", "saddle": "7.5", "sqrt": "7.6"}


def reward_grid(name: str, error_bound: float, rate_bound: float, resolution: int = 41) -> Grid:
    """Reward ``name`` of ``REWARDS`` (eq. 7.4 ``linear``, 7.5 ``saddle``, 7.6 ``sqrt``) on a
    ``resolution x resolution`` grid of ``|e| <= error_bound`` (m) by ``|de/dt| <= rate_bound``
    (m/s), the trial bounds of thesis 7.2; returns ``e, de/dt, r``, each
    ``(resolution, resolution)`` float64 with ``e`` along the first index."""
    e = torch.linspace(-error_bound, error_bound, resolution, dtype=torch.float64)
    ed = torch.linspace(-rate_bound, rate_bound, resolution, dtype=torch.float64)
    ge, ged = torch.meshgrid(e, ed, indexing="ij")
    reward, _ = REWARDS[name]
    return ge, ged, reward(ge, ged)


def value_grid(value: Approximator, learner: int, plant, resolution: int = 61) -> Grid:
    """``V`` of population member ``learner`` over the plant's value plane (its ``value_dims``,
    the other states at 0; the pendulum's ``(theta, omega)`` over ``state_low..state_high``);
    returns the two axes' grids and ``V``, each ``(resolution, resolution)`` float64 with the
    first value dimension along the first index."""
    a, b, v = plane_values(value, learner, plant, resolution)
    ga, gb = torch.meshgrid(torch.from_numpy(a), torch.from_numpy(b), indexing="ij")
    return ga, gb, v


def surface_figure(grid: Grid, xlabel: str, ylabel: str, zlabel: str, title: str,
                   elev: float = 30.0, azim: float = -60.0) -> plt.Figure:
    """The surface ``z(x, y)`` of ``grid = (x, y, z)`` in perspective, coloured by ``z``, with
    its contour lines projected on the floor."""
    x, y, z = (t.numpy() for t in grid)
    fig = plt.figure(figsize=(7.0, 5.2), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    floor = float(z.min()) - 0.15 * float(z.max() - z.min())
    surface = ax.plot_surface(x, y, z, cmap="viridis", rstride=1, cstride=1, linewidth=0.1,
                              edgecolor="k", antialiased=True)
    ax.contour(x, y, z, levels=15, zdir="z", offset=floor, cmap="viridis", linewidths=0.7)
    ax.set_zlim(floor, float(z.max()))
    ax.set(xlabel=xlabel, ylabel=ylabel, zlabel=zlabel, title=title)
    ax.view_init(elev=elev, azim=azim)
    fig.colorbar(surface, ax=ax, shrink=0.6, pad=0.08, label=zlabel)
    return fig


def reward_figure(name: str, error_bound: float, rate_bound: float,
                  resolution: int = 41) -> plt.Figure:
    """Figures 7.4 (eq. 7.4), 7.5 (eq. 7.5) and the surface of eq. 7.6 (which the thesis does not
    draw): reward ``name`` over the trial bounds, ``e`` in mm and ``de/dt`` in mm/s."""
    e, ed, r = reward_grid(name, error_bound, rate_bound, resolution)
    number = EQUATIONS[name]
    title = (f"reward of eq. {number} ({name})" if name == "sqrt"
             else f"Fig. {number}: reward of eq. {number} ({name})")
    return surface_figure((1e3 * e, 1e3 * ed, r), "e_p2p (mm)", "de_p2p/dt (mm/s)", "r",
                          title, azim=-45.0, elev=25.0)


def value_surface(value: Approximator, learner: int, plant,
                  resolution: int = 61) -> plt.Figure:
    """Figure 5.3 (section 5.2: "the value function in perspective"): ``V`` of learner
    ``learner`` over the value plane."""
    names = labels(plant)
    i, j = value_dims(plant)
    return surface_figure(value_grid(value, learner, plant, resolution), names[i], names[j],
                          "V", f"Fig. 5.3: the value function in perspective (learner {learner})")
