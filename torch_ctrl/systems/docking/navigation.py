"""Navigation: a noisy rendezvous sensor and an alpha-beta filter for the rates (thesis 6.2.1).

The sensor measures the relative position and attitude (``geometry.CHANNELS``) with white noise at
the sensor instants; the rates come from an alpha-beta filter (a steady-state Kalman filter for a
constant-velocity model) that, like the thesis's navigation filter, propagates with the known thrust
commands. Between sensor instants the navigation output is held.

Per sensor instant of period ``T`` with mean applied input ``F`` over the interval:

    a = F G^T,  z_hat- = z_hat + v_hat T + a T^2 / 2,  v_hat- = v_hat + a T,
    r = z_meas - z_hat-,  z_hat = z_hat- + alpha r,  v_hat = v_hat- + (beta / T) r.
"""

from __future__ import annotations

import torch

from torch_ctrl.systems.docking.dynamics import rowwise
from torch_ctrl.systems.docking.params import DockingParams


def input_gain(b: torch.Tensor, p: DockingParams) -> torch.Tensor:
    """``G`` (6x6): accelerations of the measured channels per input, from the chaser's side of
    the geometry (range ``-x``, ``delta_p = y + d_c beta``, roll, ``rho = beta``)."""
    c = torch.zeros(6, 6, dtype=b.dtype)
    c[0, 0] = -1.0
    c[1, 1] = c[2, 2] = 1.0
    c[1, 4] = c[2, 5] = p.port_arm
    c[3, 3] = c[4, 4] = c[5, 5] = 1.0
    return c @ b[6:, :]


class AlphaBetaNavigation:
    """Held navigation estimates ``z`` and ``z_d`` (each (P, 6)) of the measured channels."""

    def __init__(self, p: DockingParams, gain: torch.Tensor, z0: torch.Tensor) -> None:
        self.period, self.alpha, self.beta = p.sensor_period, p.filter_alpha, p.filter_beta
        self.gain = gain
        self.z = z0.clone()
        self.z_d = torch.zeros_like(z0)

    def update(self, z_meas: torch.Tensor, force_mean: torch.Tensor) -> None:
        """One sensor instant: propagate with the known input, correct with the measurement."""
        t = self.period
        a = rowwise(force_mean, self.gain)
        z_pred = self.z + self.z_d * t + a * (0.5 * t * t)
        resid = z_meas - z_pred
        self.z = z_pred + self.alpha * resid
        self.z_d = self.z_d + a * t + (self.beta / t) * resid

    def reset(self, mask: torch.Tensor, z_meas: torch.Tensor) -> None:
        """Restart the learners in ``mask`` (P,) from a measurement, rates zero."""
        m = mask[:, None]
        self.z = torch.where(m, z_meas, self.z)
        self.z_d = torch.where(m, torch.zeros_like(self.z_d), self.z_d)
