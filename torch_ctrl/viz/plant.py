"""Figures of a continuous-time run on any plant, after thesis figures 5.2-5.5.

The value over a plane of two state dimensions (the others at 0: the pendulum's
``(theta, omega)``, the cart-pole's ``(theta, omega)`` at ``x = v = 0``), with a test trial on
top; the time in the goal per trial; a test trial's states and actions; a learned model's gain
against the true one. State-space plots are limited to the approximators' region (a plant's
``state_low`` / ``state_high``); periodic dimensions are drawn wrapped into ``[-pi, pi)``; a
population is drawn as its median with the interquartile and min-max ranges.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from torch_ctrl.approximators import Approximator  # noqa: E402


def labels(plant) -> list[str]:
    """Axis labels of the state dimensions: the plant's ``labels``, else ``x0, x1, ...``."""
    return list(getattr(plant, "labels", None) or [f"x{i}" for i in range(plant.state_dim)])


def value_dims(plant) -> tuple[int, int]:
    """The two state dimensions of the value figure: the plant's ``value_dims``, else (0, 1)."""
    return tuple(getattr(plant, "value_dims", (0, 1)))


def _wrap(theta: torch.Tensor) -> torch.Tensor:
    return torch.remainder(theta + math.pi, 2 * math.pi) - math.pi


def plane(plant, resolution: int) -> tuple[np.ndarray, np.ndarray, torch.Tensor]:
    """The grid of the value plane: its two axes and the states ``(N, state_dim)``, float64."""
    i, j = value_dims(plant)
    a = torch.linspace(plant.state_low[i], plant.state_high[i], resolution, dtype=torch.float64)
    b = torch.linspace(plant.state_low[j], plant.state_high[j], resolution, dtype=torch.float64)
    states = torch.zeros(resolution * resolution, plant.state_dim, dtype=torch.float64)
    mesh = torch.stack(torch.meshgrid(a, b, indexing="ij"), -1).reshape(-1, 2)
    states[:, i], states[:, j] = mesh[:, 0], mesh[:, 1]
    return a.numpy(), b.numpy(), states


def plane_values(value: Approximator, learner: int, plant, resolution: int
                 ) -> tuple[np.ndarray, np.ndarray, torch.Tensor]:
    """``V`` of population member ``learner`` over the value plane: its two axes and
    ``(resolution, resolution)`` float64 values, the first axis along the first index."""
    a, b, grid = plane(plant, resolution)
    ref = next(value.parameters())
    x = torch.zeros(value.population, grid.shape[0], plant.state_dim, dtype=ref.dtype,
                    device=ref.device)
    x[learner] = grid.to(ref)
    with torch.no_grad():
        v = value(x)[learner, :, 0].reshape(resolution, resolution).double().cpu()
    return a, b, v


def _path(a: np.ndarray, b: np.ndarray, periodic: bool) -> tuple[np.ndarray, np.ndarray]:
    """A trajectory with NaN breaks where a wrapped angle jumps across the +-pi edge."""
    if not periodic:
        return a, b
    jumps = np.flatnonzero(np.abs(np.diff(a)) > math.pi) + 1
    return np.insert(a, jumps, np.nan), np.insert(b, jumps, np.nan)


def _axis(x: torch.Tensor, periodic: bool) -> np.ndarray:
    x = x.double().cpu()
    return (_wrap(x) if periodic else x).numpy()


def value_function(value: Approximator, learner: int, plant,
                   trajectory: torch.Tensor | None = None, resolution: int = 80) -> plt.Figure:
    """Figure 5.2: ``V`` of one learner over the value plane, with a test trial ``(T, n)`` on top
    from its start (circle) to its end (cross); the part of it outside the region (where the
    value is an extrapolation) is counted in the legend, not drawn."""
    i, j = value_dims(plant)
    a, b, v = plane_values(value, learner, plant, resolution)
    fig, ax = plt.subplots(figsize=(6.4, 4.6), layout="constrained")
    cs = ax.contourf(a, b, v.T.numpy(), levels=30, cmap="viridis")
    fig.colorbar(cs, ax=ax, label="V (reward x s)")
    if trajectory is not None:
        pa = _axis(trajectory[:, i], plant.periodic[i])
        pb = _axis(trajectory[:, j], plant.periodic[j])
        outside = (pa < a[0]) | (pa > a[-1]) | (pb < b[0]) | (pb > b[-1])
        label = "test trial" + (f" ({outside.mean():.0%} of it outside the region)"
                                if outside.any() else "")
        ax.plot(*_path(np.where(outside, np.nan, pa), pb, plant.periodic[i]), color="tab:red",
                lw=1.0, label=label)
        ax.plot(pa[0], pb[0], "o", ms=8, mfc="white", mec="k", label="start", clip_on=False,
                zorder=5)
        ax.plot(np.clip(pa[-1], a[0], a[-1]), np.clip(pb[-1], b[0], b[-1]), "X", ms=9,
                color="k", label="end", clip_on=False, zorder=5)
        ax.legend(loc="upper right", fontsize=8, framealpha=0.85)
    names = labels(plant)
    others = [names[k].split(" ")[0] for k in range(plant.state_dim) if k not in (i, j)]
    ax.set(xlim=(a[0], a[-1]), ylim=(b[0], b[-1]), xlabel=names[i], ylabel=names[j],
           title=f"value and test trial (learner {learner}"
                 + (f"; {', '.join(others)} = 0)" if others else ")"))
    return fig


# the goal metrics this module knows: title, unit, whether the y-axis starts at 0
GOALS = {"t_up": ("time in the goal region per trial", "s", True),
         "return": ("return per trial (Gymnasium's: the sum of the step rewards)", "", False)}


def time_in_goal(t_goal: torch.Tensor, success_time: float, name: str = "t_up") -> plt.Figure:
    """Figure 5.3: the goal metric ``name`` per trial over the population (``goal_per_trial``):
    the time in the goal (``t_up``, s, from 0), or a Gymnasium plant's ``return`` (no unit, its
    y-range the data's)."""
    return goal_per_trial(t_goal, success_time, name)


def goal_per_trial(values: torch.Tensor, threshold: float, name: str) -> plt.Figure:
    """The goal metric ``name`` (``(P, trials)``, higher is better) per trial: median,
    interquartile range and min-max range over the population (a population of one is its own
    line), the success threshold dashed; title, unit and y-range from ``GOALS`` (an unknown name:
    its own title, no unit, the data's range)."""
    title, unit, from_zero = GOALS.get(name, (f"{name} per trial", "", False))
    t = values.double().cpu()
    k = np.arange(1, t.shape[1] + 1)
    fig, ax = plt.subplots(figsize=(6.4, 3.6), layout="constrained")
    if t.shape[0] == 1:
        ax.plot(k, t[0].numpy(), "o-", color="tab:blue", ms=3, label="learner 0")
    else:
        q = torch.nanquantile(t, torch.tensor([0.0, 0.25, 0.5, 0.75, 1.0], dtype=t.dtype), dim=0)
        ax.fill_between(k, q[0].numpy(), q[4].numpy(), color="tab:blue", alpha=0.15, lw=0,
                        label="min-max")
        ax.fill_between(k, q[1].numpy(), q[3].numpy(), color="tab:blue", alpha=0.35, lw=0,
                        label="25-75%")
        ax.plot(k, q[2].numpy(), "o-", color="tab:blue", ms=3, lw=2,
                label=f"median of {t.shape[0]} learners")
    suffix = f" {unit}" if unit else ""
    ax.axhline(threshold, color="k", ls="--", lw=1, label=f"success (>= {threshold:g}{suffix})")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    finite = t[torch.isfinite(t)]
    low = min(float(finite.min()) if len(finite) else threshold, threshold)
    high = max(float(finite.max()) if len(finite) else threshold, threshold)
    pad = 0.05 * (high - low) or 1.0
    ax.set(xlim=(0.5, len(k) + 0.5), xlabel="trial",
           ylim=(0, high + pad) if from_zero else (low - pad, high + pad),
           ylabel=f"{name} [{unit}] (higher is better)" if unit else
           f"{name} (higher is better)", title=title)
    ax.legend(fontsize=8, loc="best")
    return fig


def state_limits(plant) -> list[tuple[float, float] | None]:
    """Per state dimension, where the plant's trial ends (drawn in ``test_trial``): the plant's
    ``state_limits`` where it has them, else ``+-track`` on the first dimension of a plant with a
    ``track`` (the cart-pole's), else none."""
    own = getattr(plant, "state_limits", None)
    if own is not None:
        return list(own)
    out: list[tuple[float, float] | None] = [None] * plant.state_dim
    track = getattr(plant, "track", None)
    if isinstance(track, (int, float)):
        out[0] = (-float(track), float(track))
    return out


def test_trial(states: torch.Tensor, dt: float, plant, learner: int = 0) -> plt.Figure:
    """Figure 5.4: each state dimension of learner ``learner``'s test trial (learning and
    exploration off) against time, periodic ones wrapped into ``[-pi, pi)``, with the plant's
    limits (``state_limits``) dotted."""
    t = (torch.arange(states.shape[0]) * dt).double().numpy()
    n = plant.state_dim
    fig, ax = plt.subplots(n, 1, figsize=(6.4, 1.6 + 1.5 * n), sharex=True, layout="constrained",
                           squeeze=False)
    limits = state_limits(plant)
    for k, name in enumerate(labels(plant)):
        periodic = plant.periodic[k]
        ax[k, 0].plot(*_path(_axis(states[:, k], periodic), t, periodic)[::-1])
        ax[k, 0].set(ylabel=name)
        if periodic:
            ax[k, 0].set(ylim=(-math.pi, math.pi), yticks=[-math.pi, 0, math.pi],
                         yticklabels=["-pi", "0", "pi"])
        if limits[k] is not None:
            for edge, label in zip(limits[k], ("limit", None)):
                ax[k, 0].axhline(edge, color="tab:red", ls=":", lw=1, label=label)
            ax[k, 0].legend(fontsize=8, loc="upper right")
    ax[0, 0].set(title=f"test trial of learner {learner} (greedy: learning and exploration off)")
    ax[-1, 0].set(xlabel="time [s]", xlim=(0, float(t[-1])))
    return fig


def action_label(plant) -> str:
    """The action's name and unit: the plant's ``action_label``, else ``u``."""
    return str(getattr(plant, "action_label", None) or "u")


def actions(u: torch.Tensor, dt: float, u_max: float, label: str = "u",
            learner: int | None = None) -> plt.Figure:
    """Figure 5.5: the actions of a test trial (of learner ``learner`` where given), between
    their bounds ``+-u_max``, on a y-axis named ``label`` (``action_label(plant)``: name and
    unit)."""
    t = torch.arange(u.shape[0]) * dt
    fig, ax = plt.subplots(figsize=(6.4, 3), layout="constrained")
    for j in range(u.shape[1]):
        ax.plot(t.numpy(), u[:, j].double().numpy(), label=f"u{j}" if u.shape[1] > 1 else None)
    ax.axhline(u_max, color="k", ls=":", lw=1, label=f"+-{u_max:g} (bounds)")
    ax.axhline(-u_max, color="k", ls=":", lw=1)
    who = "test trial" if learner is None else f"test trial of learner {learner}"
    ax.set(xlabel="time [s]", ylabel=label, title=f"action ({who})",
           xlim=(0, float(t[-1])), ylim=(-1.1 * u_max, 1.1 * u_max))
    ax.legend(fontsize=8, loc="upper right")
    return fig


def model_gain(learned: Callable[[torch.Tensor], torch.Tensor],
               true: Callable[[torch.Tensor], torch.Tensor], plant, row: int,
               resolution: int = 40) -> plt.Figure:
    """The learned model gain ``d f_row / du`` over the value plane beside its error against the
    true gain (a diverging map centred on 0). ``learned(states (N, n)) -> (N,)`` and
    ``true(states) -> (N,)`` evaluate one learner's gain at ``u = 0`` and the plant's own."""
    a, b, grid = plane(plant, resolution)
    g = learned(grid).double().cpu().reshape(resolution, resolution)
    ref = true(grid).double().cpu().reshape(resolution, resolution)
    names = labels(plant)
    i, j = value_dims(plant)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    low = min(0.0, float(g.min()), float(ref.min()))
    high = max(float(g.max()), float(ref.max())) * 1.02 + 1e-12
    cs = ax[0].contourf(a, b, g.T.numpy(), levels=MaxNLocator(nbins=24).tick_values(low, high),
                        cmap="viridis")
    fig.colorbar(cs, ax=ax[0], label=f"learned d f{row}/du")
    ax[0].set(xlabel=names[i], ylabel=names[j], title="learned model gain")
    err = (g - ref).T.numpy()
    span = max(float(np.abs(err).max()), 1e-12)
    cs = ax[1].contourf(a, b, err, levels=MaxNLocator(nbins=24, symmetric=True)
                        .tick_values(-span, span), cmap="RdBu_r")
    fig.colorbar(cs, ax=ax[1], label="learned - true")
    ax[1].set(xlabel=names[i], title="error against the true gain")
    for x in ax:
        x.set(xlim=(a[0], a[-1]), ylim=(b[0], b[-1]))
    return fig


def jacobian_u(plant, states: torch.Tensor) -> torch.Tensor:
    """``d f / d u_0`` at ``u = 0``, ``(N, state_dim)``, of a plant with ``f``, by autograd."""
    u = torch.zeros(states.shape[0], plant.action_dim, dtype=states.dtype, requires_grad=True)
    f = plant.f(states, u)
    rows = [torch.autograd.grad(f[:, r].sum(), u, retain_graph=True)[0][:, 0]
            for r in range(f.shape[1])]
    return torch.stack(rows, 1)


def true_gain(plant, row: int) -> Callable[[torch.Tensor], torch.Tensor]:
    """``states -> d f_row / du_0`` at ``u = 0`` of a plant with ``f`` (``jacobian_u``)."""
    return lambda states: jacobian_u(plant, states)[:, row]

