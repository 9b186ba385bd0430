"""Pendulum figures after thesis figures 5.2-5.5, and the learned model's gain.

Every state-space plot is limited to the approximators' grid, ``theta`` in ``[-pi, pi)`` and
``omega`` in ``[-omega_max, omega_max]``; trial axes have integer ticks; a population is drawn as
its median with the interquartile range and the min-max range, not as unlabelled lines.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from torch_ctrl.approximators import Approximator  # noqa: E402

GAIN_UNITS = "rad/s² per N m"     # d omega_dot / du of eq. 5.2: 1 / (m l^2)


def _wrap(theta: torch.Tensor) -> torch.Tensor:
    return torch.remainder(theta + math.pi, 2 * math.pi) - math.pi


def _grid(omega_max: float, resolution: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    th = torch.linspace(-math.pi, math.pi, resolution, dtype=torch.float64)
    om = torch.linspace(-omega_max, omega_max, resolution, dtype=torch.float64)
    return th, om, torch.stack(torch.meshgrid(th, om, indexing="ij"), -1).reshape(-1, 2)


def _path(theta: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A trajectory with NaN breaks where the wrapped angle jumps across the +-pi edge."""
    jumps = np.flatnonzero(np.abs(np.diff(theta)) > math.pi) + 1
    return np.insert(theta, jumps, np.nan), np.insert(omega, jumps, np.nan)


def value_function(value: Approximator, learner: int, omega_max: float,
                   trajectory: torch.Tensor | None = None, resolution: int = 80) -> plt.Figure:
    """Figure 5.2: ``V(theta, omega)`` of one learner on the grid, with a trajectory ``(T, 2)``
    on top from its start (circle) to its end (cross); the part of it beyond ``omega_max`` (where
    the value function is an extrapolation) is counted in the legend, not drawn."""
    th, om, grid = _grid(omega_max, resolution)
    ref = next(value.parameters())
    x = torch.zeros(value.population, grid.shape[0], 2, dtype=ref.dtype, device=ref.device)
    x[learner] = grid.to(ref)
    with torch.no_grad():
        v = value(x)[learner, :, 0].reshape(resolution, resolution).double().cpu()
    fig, ax = plt.subplots(figsize=(6.4, 4.6), layout="constrained")
    cs = ax.contourf(th.numpy(), om.numpy(), v.T.numpy(), levels=30, cmap="viridis")
    fig.colorbar(cs, ax=ax, label="V (reward x s)")
    if trajectory is not None:
        tr = trajectory.double().cpu()
        theta, omega = _wrap(tr[:, 0]).numpy(), tr[:, 1].numpy()
        outside = np.abs(omega) > omega_max
        shown = np.where(outside, np.nan, omega)
        label = "test trial" + (f" ({outside.mean():.0%} of it beyond the grid)"
                                if outside.any() else "")
        ax.plot(*_path(theta, shown), color="tab:red", lw=1.0, label=label)
        ax.plot(theta[0], omega[0], "o", ms=8, mfc="white", mec="k", label="start", clip_on=False,
                zorder=5)
        ax.plot(theta[-1], np.clip(omega[-1], -omega_max, omega_max), "X", ms=9, color="k",
                label="end", clip_on=False, zorder=5)
        ax.legend(loc="upper right", fontsize=8, framealpha=0.85)
    ax.set(xlim=(-math.pi, math.pi), ylim=(-omega_max, omega_max), xlabel="theta [rad]",
           ylabel="omega [rad/s]", title=f"value function and test trial (learner {learner})")
    return fig


def time_up(t_up: torch.Tensor, success_time: float) -> plt.Figure:
    """Figure 5.3: time up per trial over the population: median, interquartile range and
    min-max range (a population of one is its own line)."""
    t = t_up.double().cpu()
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
    ax.axhline(success_time, color="k", ls="--", lw=1, label=f"success (> {success_time:g} s)")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set(xlim=(0.5, len(k) + 0.5), ylim=(0, None), xlabel="trial", ylabel="t_up [s]",
           title="time in the up position")
    ax.legend(fontsize=8, loc="upper left")
    return fig


def test_trial(states: torch.Tensor, dt: float) -> plt.Figure:
    """Figure 5.4: angle (wrapped into ``[-pi, pi)``, 0 upright) and angular velocity of a test
    trial (learning and exploration off)."""
    t = torch.arange(states.shape[0]) * dt
    fig, ax = plt.subplots(2, 1, figsize=(6.4, 4.6), sharex=True, layout="constrained")
    theta, time = _path(_wrap(states[:, 0].double().cpu()).numpy(), t.double().numpy())
    ax[0].plot(time, theta)
    ax[0].axhspan(-math.pi / 4, math.pi / 4, color="tab:green", alpha=0.15, lw=0,
                  label="up (|theta| < pi/4)")
    ax[0].set(ylabel="theta [rad]", title="test trial", ylim=(-math.pi, math.pi),
              yticks=[-math.pi, -math.pi / 2, 0, math.pi / 2, math.pi],
              yticklabels=["-pi", "-pi/2", "0", "pi/2", "pi"])
    ax[0].legend(fontsize=8, loc="upper right")
    ax[1].plot(t.numpy(), states[:, 1].double().numpy())
    ax[1].set(xlabel="time [s]", ylabel="omega [rad/s]", xlim=(0, float(t[-1])))
    return fig


def torque(actions: torch.Tensor, dt: float, u_max: float) -> plt.Figure:
    """Figure 5.5: control torque of the test trial, between its bounds ``+-u_max``."""
    t = torch.arange(actions.shape[0]) * dt
    fig, ax = plt.subplots(figsize=(6.4, 3), layout="constrained")
    ax.plot(t.numpy(), actions[:, 0].double().numpy())
    ax.axhline(u_max, color="k", ls=":", lw=1, label="+-u_max")
    ax.axhline(-u_max, color="k", ls=":", lw=1)
    ax.set(xlabel="time [s]", ylabel="u [N m]", title="control torque (test trial)",
           xlim=(0, float(t[-1])), ylim=(-1.1 * u_max, 1.1 * u_max))
    ax.legend(fontsize=8, loc="upper right")
    return fig


def model_gain(gain_fn, omega_max: float, true_gain: float, resolution: int = 40) -> plt.Figure:
    """Learned model gain ``d omega_dot / du`` over the grid (a sequential colour map from 0 to
    the largest gain, the true gain marked on the colour bar) beside its error against the true
    gain (a diverging map centred on 0).

    ``gain_fn(states (N, 2)) -> (N,)`` evaluates one learner's learned gain at ``u = 0``.
    """
    th, om, grid = _grid(omega_max, resolution)
    g = gain_fn(grid).double().cpu().reshape(resolution, resolution)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    low = min(0.0, float(g.min()))
    high = max(float(g.max()), true_gain) * 1.02
    cs = ax[0].contourf(th.numpy(), om.numpy(), g.T.numpy(),
                        levels=MaxNLocator(nbins=24).tick_values(low, high), cmap="viridis")
    bar = fig.colorbar(cs, ax=ax[0], label=f"learned gain [{GAIN_UNITS}]\n(white line: true gain)")
    bar.ax.axhline(true_gain, color="white", lw=2)
    ax[0].set(xlabel="theta [rad]", ylabel="omega [rad/s]", title="learned model gain")
    err = (g - true_gain).T.numpy()
    span = max(float(np.abs(err).max()), 1e-12)
    cs = ax[1].contourf(th.numpy(), om.numpy(), err,
                        levels=MaxNLocator(nbins=24, symmetric=True).tick_values(-span, span),
                        cmap="RdBu_r")
    fig.colorbar(cs, ax=ax[1], label=f"learned - true [{GAIN_UNITS}]")
    ax[1].set(xlabel="theta [rad]", title=f"error against the true gain {true_gain:g}")
    for a in ax:
        a.set(xlim=(-math.pi, math.pi), ylim=(-omega_max, omega_max))
    return fig
