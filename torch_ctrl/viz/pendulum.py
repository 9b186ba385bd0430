"""Pendulum figures after thesis figures 5.2-5.5."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from torch_ctrl.approximators import Approximator  # noqa: E402


def _wrap(theta: torch.Tensor) -> torch.Tensor:
    return torch.remainder(theta + math.pi, 2 * math.pi) - math.pi


def value_function(value: Approximator, learner: int, omega_max: float,
                   trajectory: torch.Tensor | None = None, resolution: int = 80) -> plt.Figure:
    """Figure 5.2: ``V(theta, omega)`` of one learner with a trajectory ``(T, 2)`` on top (the
    plot widens past ``omega_max`` to hold the trajectory; the NRBF extends its edge values)."""
    if trajectory is not None:
        omega_max = max(omega_max, float(trajectory[:, 1].abs().max()) * 1.05)
    th = torch.linspace(-math.pi, math.pi, resolution, dtype=torch.float64)
    om = torch.linspace(-omega_max, omega_max, resolution, dtype=torch.float64)
    grid = torch.stack(torch.meshgrid(th, om, indexing="ij"), -1).reshape(-1, 2)
    ref = next(value.parameters())
    x = torch.zeros(value.population, grid.shape[0], 2, dtype=ref.dtype, device=ref.device)
    x[learner] = grid.to(ref)
    with torch.no_grad():
        v = value(x)[learner, :, 0].reshape(resolution, resolution).double().cpu()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    cs = ax.contourf(th.numpy(), om.numpy(), v.T.numpy(), levels=30, cmap="gray")
    fig.colorbar(cs, ax=ax, label="V")
    if trajectory is not None:
        tr = trajectory.double().cpu()
        ax.plot(_wrap(tr[:, 0]).numpy(), tr[:, 1].numpy(), ".", ms=1.5, color="tab:red",
                label="test trial")
        ax.legend(loc="upper right")
    ax.set(xlabel="theta [rad]", ylabel="omega [rad/s]",
           title=f"value function and test trial (learner {learner})")
    return fig


def time_up(t_up: torch.Tensor, success_time: float) -> plt.Figure:
    """Figure 5.3: time up per trial, every learner faint and the population mean bold."""
    fig, ax = plt.subplots(figsize=(6, 3.5))
    k = torch.arange(1, t_up.shape[1] + 1)
    for row in t_up:
        ax.plot(k.numpy(), row.numpy(), color="tab:blue", alpha=0.15, lw=0.8)
    ax.plot(k.numpy(), t_up.nanmean(0).numpy(), color="tab:blue", lw=2, label="mean")
    ax.axhline(success_time, color="k", ls="--", lw=1, label="success")
    ax.set(xlabel="trial", ylabel="t_up [s]", title="time in the up position")
    ax.legend()
    return fig


def test_trial(states: torch.Tensor, dt: float) -> plt.Figure:
    """Figure 5.4: angle and angular velocity of a test trial (learning and exploration off)."""
    t = torch.arange(states.shape[0]) * dt
    fig, ax = plt.subplots(2, 1, figsize=(6, 4.5), sharex=True)
    ax[0].plot(t.numpy(), states[:, 0].double().numpy())
    ax[0].set(ylabel="theta [rad]", title="test trial")
    ax[1].plot(t.numpy(), states[:, 1].double().numpy())
    ax[1].set(xlabel="time [s]", ylabel="omega [rad/s]")
    return fig


def torque(actions: torch.Tensor, dt: float, u_max: float) -> plt.Figure:
    """Figure 5.5: control torque of the test trial."""
    t = torch.arange(actions.shape[0]) * dt
    fig, ax = plt.subplots(figsize=(6, 3))
    ax.plot(t.numpy(), actions[:, 0].double().numpy())
    ax.axhline(u_max, color="k", ls=":", lw=1)
    ax.axhline(-u_max, color="k", ls=":", lw=1)
    ax.set(xlabel="time [s]", ylabel="u [N m]", title="control torque (test trial)")
    return fig


def model_gain(gain_fn, omega_max: float, true_gain: float, resolution: int = 40) -> plt.Figure:
    """Learned model gain ``d omega_dot / du`` over the state space beside the true one.

    ``gain_fn(states (N, 2)) -> (N,)`` evaluates one learner's learned gain at ``u = 0``.
    """
    th = torch.linspace(-math.pi, math.pi, resolution, dtype=torch.float64)
    om = torch.linspace(-omega_max, omega_max, resolution, dtype=torch.float64)
    grid = torch.stack(torch.meshgrid(th, om, indexing="ij"), -1).reshape(-1, 2)
    g = gain_fn(grid).double().cpu().reshape(resolution, resolution)
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    vmax = max(float(g.abs().max()), abs(true_gain)) * 1.05
    cs = ax[0].contourf(th.numpy(), om.numpy(), g.T.numpy(), levels=30, cmap="RdBu_r",
                        vmin=-vmax, vmax=vmax)
    fig.colorbar(cs, ax=ax[0], label="learned d omega_dot / du")
    ax[0].set(xlabel="theta [rad]", ylabel="omega [rad/s]", title="learned model gain")
    cs = ax[1].contourf(th.numpy(), om.numpy(), (g - true_gain).T.numpy(), levels=30,
                        cmap="RdBu_r")
    fig.colorbar(cs, ax=ax[1], label="learned - true")
    ax[1].set(xlabel="theta [rad]", title=f"error against the true gain {true_gain:g}")
    return fig
