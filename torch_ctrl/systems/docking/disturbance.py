"""ISS docking-port motion: a rounded saw-tooth as a truncated Fourier series (thesis 6.6).

The station's flexibility and attitude limit cycle rotate its docking axis about the ISS centre of
mass; the port, at arm ``L_t``, moves laterally in a saw-tooth whose corners are rounded by the
station's thrust level and inertia. The simulator represents it, as the thesis does, by the first
``K`` (= 10) harmonics of the saw-tooth's Fourier series.

Unit saw-tooth ``s`` of phase ``x``: rises linearly from -1 to +1 over a fraction ``r`` of the
period (centred on ``x = 0``) and falls back over the rest. It is odd, so

    s(x) = sum_k b_k sin(k x),   b_k = 2 sin(k pi r) / (k^2 pi^2 r (1 - r))

(``r = 1/2`` gives the triangle wave ``8 sin(k pi/2) / (k pi)^2``). The port's lateral
displacement on axis ``a`` (y or z) is ``w_a(t) = A_a s(2 pi t / T_a + phase_a)``.
"""

from __future__ import annotations

import math

import torch


def sawtooth_coefficients(rise_fraction: float, harmonics: int) -> torch.Tensor:
    """Sine coefficients ``b_1..b_K`` of the unit saw-tooth with rise fraction ``r``."""
    r = rise_fraction
    k = torch.arange(1, harmonics + 1, dtype=torch.float64)
    return 2 * torch.sin(k * math.pi * r) / (k ** 2 * math.pi ** 2 * r * (1 - r))


class PortMotion:
    """Lateral (y, z) displacement of the ISS docking port and its rate, for P learners.

    ``amplitude``, ``period``, ``rise_fraction``: per axis (y, z); ``phase``: (P, 2) radians.
    """

    def __init__(self, amplitude: tuple[float, float], period: tuple[float, float],
                 rise_fraction: tuple[float, float], harmonics: int, phase: torch.Tensor) -> None:
        b = torch.stack([sawtooth_coefficients(r, harmonics) for r in rise_fraction])  # (2, K)
        self.coeff = (torch.tensor(amplitude, dtype=torch.float64)[:, None] * b).to(phase)
        self.omega = torch.tensor([2 * math.pi / T for T in period], dtype=torch.float64,
                                  device=phase.device)
        self.k = torch.arange(1, harmonics + 1, dtype=torch.float64, device=phase.device)
        self.phase = phase.double()

    def __call__(self, t: float) -> tuple[torch.Tensor, torch.Tensor]:
        """``(w, w_d)`` at time ``t``: each (P, 2), metres and metres per second."""
        arg = self.k * (self.omega * t + self.phase)[..., None]          # (P, 2, K), float64
        w = (self.coeff * torch.sin(arg).to(self.coeff)).sum(-1)
        w_d = (self.coeff * (self.k * self.omega[:, None]).to(self.coeff)
               * torch.cos(arg).to(self.coeff)).sum(-1)
        return w, w_d
