"""Replays of a test trial as GIF animations (matplotlib's ``PillowWriter``), drawn from the
trial's states, so they need no renderer (Gymnasium's ``render_mode="rgb_array"`` needs pygame
for its classic-control environments and an OpenGL context for MuJoCo's).

- ``pendulum_gif``: a pendulum (``theta = 0`` upright), its torque as an arc at the pivot;
- ``cartpole_gif``: a cart on its track (the track's limits drawn) and its pole;
- ``trace_gif``: any plant, its state dimensions and action drawn up to the frame's time;
- ``docking_gif``: the docking's port-to-port errors and forces.

Frames are 480 px or more on a side with 11-point text; each GIF plays in real time (``fps``
frames per simulated second).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402

DPI = 100
FONT = 11


def _frames(n: int, dt: float, fps: int) -> list[int]:
    """The step indices shown at ``fps`` frames per simulated second (one every ``1 / fps``
    s from the first)."""
    return list(range(0, n, max(1, round(1.0 / (fps * dt)))))


def _save(fig: plt.Figure, draw, frames: list[int], path: Path, fps: int) -> Path:
    anim = FuncAnimation(fig, draw, frames=frames, blit=True)
    anim.save(str(path), writer=PillowWriter(fps=fps))
    plt.close(fig)
    return Path(path)


def pendulum_gif(states: np.ndarray, torque: np.ndarray, dt: float, u_max: float,
                 up_angle: float, path: Path, fps: int = 10, angle: int = 0,
                 unit: str = "N m") -> Path:
    """Animation of a swing-up: ``states`` (T, n) with the angle in column ``angle``
    (``theta = 0`` upright), ``torque`` (T,) drawn as an arc at the pivot (full at ``u_max``),
    the time, the torque and the time so far within ``up_angle`` of upright (``t_up``)."""
    frames = _frames(len(states), dt, fps)
    theta = states[:, angle]
    wrapped = np.remainder(theta + np.pi, 2 * np.pi) - np.pi
    t_up = np.cumsum(np.abs(wrapped) < up_angle) * dt
    fig, ax = plt.subplots(figsize=(4.8, 4.8), dpi=DPI)
    fig.subplots_adjust(0.02, 0.02, 0.98, 0.98)
    ax.set(xlim=(-1.3, 1.3), ylim=(-1.3, 1.3), aspect="equal", xticks=[], yticks=[])
    ax.add_patch(plt.Circle((0, 0), 1.0, fill=False, ls=":", color="0.7"))
    for sign in (-1, 1):                                      # the "up" sector of t_up
        ax.plot([0, 1.2 * math.sin(sign * up_angle)], [0, 1.2 * math.cos(up_angle)],
                color="tab:green", lw=1, alpha=0.5)
    rod, = ax.plot([], [], "-", lw=4, color="tab:blue")
    bob, = ax.plot([], [], "o", ms=16, color="tab:blue")
    arc, = ax.plot([], [], "-", lw=3, color="tab:red")
    text = ax.text(-1.25, -1.25, "", fontsize=FONT, family="monospace", va="bottom")
    suffix = f" {unit}" if unit else ""

    def draw(k: int):
        th = theta[k]
        x, y = math.sin(th), math.cos(th)
        rod.set_data([0, x], [0, y])
        bob.set_data([x], [y])
        span = torque[k] / u_max * math.pi / 2                 # the torque as an arc at the pivot
        a = np.linspace(0, span, 20) + math.pi / 2
        arc.set_data(0.25 * np.cos(a), 0.25 * np.sin(a))
        text.set_text(f"t {k * dt:5.2f} s  u {torque[k]:+5.2f}{suffix}\nt_up {t_up[k]:5.2f} s")
        return rod, bob, arc, text

    return _save(fig, draw, frames, path, fps)


def cartpole_gif(states: np.ndarray, force: np.ndarray, dt: float, u_max: float,
                 track: float, path: Path, fps: int = 10, position: int = 0, angle: int = 2,
                 pole: float = 1.0, unit: str = "N") -> Path:
    """Animation of a cart-pole: the cart at ``states[:, position]`` (m) on a track with its
    limits at ``+-track``, the pole (``pole`` m drawn, ``theta = 0`` upright, positive towards
    ``+x``) at ``states[:, angle]``, the push ``force`` (T,) as an arrow (full at ``u_max``)."""
    frames = _frames(len(states), dt, fps)
    x, theta = states[:, position], states[:, angle]
    span = max(track, float(np.abs(x).max())) + pole + 0.2
    fig, ax = plt.subplots(figsize=(6.4, 3.2), dpi=DPI)
    fig.subplots_adjust(0.02, 0.02, 0.98, 0.98)
    ax.set(xlim=(-span, span), ylim=(-1.35 * pole, 1.35 * pole), aspect="equal", xticks=[],
           yticks=[])
    ax.axhline(0, color="0.6", lw=1)
    for sign in (-1, 1):
        ax.axvline(sign * track, color="tab:red", ls=":", lw=1.5)
    ax.text(track, -1.3 * pole, "track limit", fontsize=FONT, color="tab:red", ha="right")
    cart, = ax.plot([], [], "s", ms=22, color="0.3")
    rod, = ax.plot([], [], "-", lw=4, color="tab:blue")
    push, = ax.plot([], [], "-", lw=3, color="tab:orange")
    text = ax.text(-span + 0.1, 1.3 * pole, "", fontsize=FONT, family="monospace", va="top")
    suffix = f" {unit}" if unit else ""

    def draw(k: int):
        cx, th = x[k], theta[k]
        cart.set_data([cx], [0])
        rod.set_data([cx, cx + pole * math.sin(th)], [0, pole * math.cos(th)])
        push.set_data([cx, cx + 0.6 * force[k] / u_max], [-0.15, -0.15])
        text.set_text(f"t {k * dt:5.2f} s  x {cx:+5.2f} m  u {force[k]:+6.2f}{suffix}")
        return cart, rod, push, text

    return _save(fig, draw, frames, path, fps)


def trace_gif(states: np.ndarray, actions: np.ndarray, dt: float, labels: list[str],
              action_label: str, path: Path, fps: int = 10) -> Path:
    """Animation of any plant's trial: each state dimension (``labels``) and the action drawn
    up to the frame's time."""
    frames = _frames(len(states), dt, fps)
    t = np.arange(len(states)) * dt
    series = [*states.T, *actions.T]
    names = [*labels, *([action_label] * actions.shape[1])]
    fig, axes = plt.subplots(len(series), 1, figsize=(6.4, 1.2 + 1.3 * len(series)), dpi=DPI,
                             sharex=True, layout="constrained", squeeze=False)
    lines = []
    for ax, s, name in zip(axes[:, 0], series, names):
        low, high = float(np.nanmin(s)), float(np.nanmax(s))
        pad = 0.05 * (high - low) or 1.0
        ax.set(xlim=(0, max(t[-1], dt)), ylim=(low - pad, high + pad))
        ax.set_ylabel(name, fontsize=FONT - 2)
        lines.append(ax.plot([], [], lw=1.5)[0])
    axes[-1, 0].set_xlabel("time [s]", fontsize=FONT)

    def draw(k: int):
        for line, s in zip(lines, series):
            line.set_data(t[:k + 1], s[:k + 1])
        return lines

    return _save(fig, draw, frames, path, fps)


def docking_gif(t: np.ndarray, e_p2p: np.ndarray, force: np.ndarray, error_bound: float,
                thrust_max: float, path: Path, fps: int = 10, seconds_per_frame: float = 10.0
                ) -> Path:
    """Animation of a docking run as a GIF: the port-to-port errors ``e_p2p`` (T, 2) (y, z, m)
    and the lateral forces ``force`` (T, 2) (N) drawn up to the frame's time ``t`` (T,), with
    the error bound and thrust limits (thesis figures 7.1-7.3)."""
    frames = list(np.searchsorted(t, np.arange(t[0], t[-1] + 1e-9, seconds_per_frame),
                                  side="right"))
    fig, (ax_e, ax_f) = plt.subplots(2, 1, figsize=(6.4, 5.0), dpi=DPI, sharex=True)
    lines = []
    for ax, data, limit, label in ((ax_e, e_p2p * 1000, error_bound * 1000, "e_p2p [mm]"),
                                   (ax_f, force, thrust_max, "force [N]")):
        ax.set(xlim=(t[0], t[-1]), ylim=(-1.1 * limit, 1.1 * limit), ylabel=label)
        for sign in (-1, 1):
            ax.axhline(sign * limit, color="k", ls=":", lw=0.8)
        lines += [ax.plot([], [], lw=1.2, label=axis)[0] for axis in ("y", "z")]
        ax.legend(loc="upper right", fontsize=FONT - 1)
    ax_f.set(xlabel="time [s]")
    fig.tight_layout()                       # the y-labels inside the frame
    series = [e_p2p[:, 0] * 1000, e_p2p[:, 1] * 1000, force[:, 0], force[:, 1]]

    def draw(n: int):
        for line, s in zip(lines, series):
            line.set_data(t[:n], s[:n])
        return lines

    return _save(fig, draw, frames, path, fps)
