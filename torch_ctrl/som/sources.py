"""Data the chapter-4 figures are drawn from.

``VisitedStates`` is what a controller's run supplies (visited states, actions, their values and
the value function itself); the figures take one as an argument, so a pendulum run's data replace
the synthetic set without changing the figure code. ``synthetic_swing_up`` is a stand-in with the
shape of a swing-up: growing swings around the bottom (``theta = +-pi``), then a stay near the top
(``theta = 0``), with a value-like surface ``V = cos(theta) - 0.05 omega^2`` (not a learned value).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class VisitedStates:
    """States ``(N, d)``, actions ``(N, a)``, values ``(N,)`` and ``value(states) -> values``."""

    states: torch.Tensor
    actions: torch.Tensor
    values: torch.Tensor
    value: Callable[[torch.Tensor], torch.Tensor]


def four_clusters(samples: int, dim: int = 10, spread: float = 0.5,
                  seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Figure 4.1's data: ``samples`` points in four Gaussian clusters of std ``spread`` around
    random centres of std 3 in ``R^dim``; returns ``(points (N, dim), labels (N,))``."""
    g = torch.Generator().manual_seed(seed)
    centres = 3.0 * torch.randn(4, dim, generator=g, dtype=torch.float64)
    labels = torch.arange(samples) % 4
    points = centres[labels] + spread * torch.randn(samples, dim, generator=g, dtype=torch.float64)
    return points, labels


def swing_up_value(states: torch.Tensor) -> torch.Tensor:
    """The synthetic value-like surface ``cos(theta) - 0.05 omega^2``."""
    return torch.cos(states[:, 0]) - 0.05 * states[:, 1] ** 2


def synthetic_swing_up(samples: int, u_max: float = 5.0, seed: int = 0) -> VisitedStates:
    """``samples`` states ``(theta, omega)`` shaped like a swing-up trajectory with actions
    ``u = u_max tanh(omega)`` (pumping energy) and the values of ``swing_up_value``."""
    g = torch.Generator().manual_seed(seed)
    t = torch.linspace(0.0, 1.0, samples, dtype=torch.float64)
    swing = t < 0.7
    amplitude = 0.3 + (math.pi - 0.3) * (t / 0.7).clamp(max=1.0)
    phase = 2 * math.pi * 6 * t
    from_bottom = torch.where(swing, amplitude * torch.sin(phase), math.pi + 0.2 * torch.sin(phase))
    peak_rate = 2 * math.sqrt(9.8) * torch.sin(amplitude / 2)  # a free swing of that size
    omega = torch.where(swing, peak_rate * torch.cos(phase), 0.5 * torch.cos(phase))
    theta = torch.remainder(math.pi + from_bottom + math.pi, 2 * math.pi) - math.pi
    states = torch.stack((theta, omega), 1)
    states = states + 0.05 * torch.randn(samples, 2, generator=g, dtype=torch.float64)
    actions = (u_max * torch.tanh(states[:, 1]))[:, None]
    return VisitedStates(states, actions, swing_up_value(states), swing_up_value)
