"""The three reward functions of thesis section 7.2 and their termination penalties.

``e`` is the port-to-port error ``e_p2p`` (m) and ``e_d`` its rate (m/s), per lateral axis.
"""

from __future__ import annotations

from collections.abc import Callable

import torch


def linear(e: torch.Tensor, e_d: torch.Tensor) -> torch.Tensor:
    """Eq. 7.4: ``r = -(1/0.05) |e + 10 e_d|``."""
    return -(1 / 0.05) * (e + 10 * e_d).abs()


def saddle(e: torch.Tensor, e_d: torch.Tensor) -> torch.Tensor:
    """Eq. 7.5: ``r = -42 (e^2 + 10 e e_d + 100 e_d^2)``."""
    return -42 * (e * e + 10 * e * e_d + 100 * e_d * e_d)


def sqrt(e: torch.Tensor, e_d: torch.Tensor) -> torch.Tensor:
    """Eq. 7.6: ``r = -75 sqrt(e^2 + 15 e e_d + 100 e_d^2)`` (the radicand is positive definite)."""
    return -75 * (e * e + 15 * e * e_d + 100 * e_d * e_d).clamp_min(0).sqrt()


REWARDS: dict[str, tuple[Callable[[torch.Tensor, torch.Tensor], torch.Tensor], float]] = {
    "linear": (linear, -15.0),   # thesis 7.2: -15 on premature termination
    "saddle": (saddle, -25.0),   # thesis 7.2: -25 on premature termination
    "sqrt": (sqrt, -25.0),       # thesis gives none; -25 as for 7.5 (assumption)
}
