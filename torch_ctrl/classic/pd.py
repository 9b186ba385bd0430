"""PD control: ``u = sat(K_p e + K_d e_d)``, gains from a closed-loop bandwidth (thesis 6.5, 7.1).

For a loop ``M e_dd = -u`` (mass or inertia ``M``), ``K_p = M w^2`` and ``K_d = 2 zeta w M`` give
the closed-loop characteristic ``s^2 + 2 zeta w s + w^2``: natural frequency ``w`` (the bandwidth)
and damping ratio ``zeta``.
"""

from __future__ import annotations

import torch


def pd_gains(inertia: torch.Tensor, bandwidth: torch.Tensor, damping: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor]:
    """``(K_p, K_d)`` placing each loop's poles at natural frequency ``bandwidth`` (rad/s)."""
    return inertia * bandwidth ** 2, 2 * damping * bandwidth * inertia


class PD:
    """Batched PD law over L loops: ``act(e, e_d)`` with ``e``, ``e_d`` of shape (P, L)."""

    def __init__(self, kp: torch.Tensor, kd: torch.Tensor, u_max: torch.Tensor) -> None:
        self.kp, self.kd, self.u_max = kp, kd, u_max

    def act(self, e: torch.Tensor, e_d: torch.Tensor) -> torch.Tensor:
        """Saturated command (P, L)."""
        return torch.clamp(self.kp * e + self.kd * e_d, -self.u_max, self.u_max)
