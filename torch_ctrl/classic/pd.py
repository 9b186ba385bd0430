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


class NormalisedPD:
    """PD law on normalised errors for learner rows: ``u = sat(k_e x_0 + k_r x_1)`` in
    ``[-1, 1]`` (a fraction of the thrust limit), with ``x = (e / e_max, e_d / r_max, ...)``.

    The same law as ``PD`` on the unnormalised errors, ``k_e = K_p e_max / u_max`` and
    ``k_r = K_d r_max / u_max``; it acts on the learners' own state view, so PD runs through the
    learners' loop (``act(x, grad_x, noise)``, the value gradient unused).
    """

    action_dim = 1
    model = None

    def __init__(self, k_e: torch.Tensor, k_r: torch.Tensor) -> None:
        self.k_e, self.k_r = k_e, k_r

    def act(self, x: torch.Tensor, grad_x: torch.Tensor | None = None,
            noise: torch.Tensor | None = None) -> torch.Tensor:
        """Command (N, 1) for states ``x`` (N, n >= 2); ``noise`` (N, 1) is added if given."""
        u = self.k_e * x[:, :1] + self.k_r * x[:, 1:2]
        if noise is not None:
            u = u + noise
        return u.clamp(-1.0, 1.0)
