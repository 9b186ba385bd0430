"""The ISS port motion equals the 10-term Fourier series of its saw-tooth."""

from __future__ import annotations

import math

import numpy as np
import torch

from torch_ctrl.systems.docking.disturbance import PortMotion, sawtooth_coefficients


def sawtooth(x: np.ndarray, r: float) -> np.ndarray:
    """Unit saw-tooth: rises -1 -> 1 over |x| < pi r, falls back over the rest of the period."""
    x = (x + math.pi) % (2 * math.pi) - math.pi
    rise = x / (math.pi * r)
    fall = np.where(x > 0, (math.pi - x), -(math.pi + x)) / (math.pi * (1 - r))
    return np.where(np.abs(x) <= math.pi * r, rise, fall)


def test_coefficients_match_numerical_fourier_integrals():
    for r in (0.5, 0.65, 0.8):
        x = np.linspace(-math.pi, math.pi, 400001)
        s = sawtooth(x, r)
        want = [np.trapezoid(s * np.sin(k * x), x) / math.pi for k in range(1, 11)]
        np.testing.assert_allclose(sawtooth_coefficients(r, 10).numpy(), want, atol=1e-7)


def test_port_motion_is_its_ten_term_series():
    phase = torch.tensor([[0.3, 1.1], [2.0, -0.5]], dtype=torch.float64)
    motion = PortMotion((0.1, 0.08), (250.0, 300.0), (0.65, 0.6), 10, phase)
    for t in (0.0, 17.0, 123.4, 9999.0):
        w, w_d = motion(t)
        for i in range(2):
            for a, (amp, per, r) in enumerate(((0.1, 250.0, 0.65), (0.08, 300.0, 0.6))):
                om, ph = 2 * math.pi / per, float(phase[i, a])
                b = [2 * math.sin(k * math.pi * r) / (k * k * math.pi ** 2 * r * (1 - r))
                     for k in range(1, 11)]
                want = amp * sum(bk * math.sin(k * (om * t + ph)) for k, bk in enumerate(b, 1))
                want_d = amp * sum(bk * k * om * math.cos(k * (om * t + ph))
                                   for k, bk in enumerate(b, 1))
                assert abs(float(w[i, a]) - want) < 1e-12
                assert abs(float(w_d[i, a]) - want_d) < 1e-12
    # ten harmonics round the saw-tooth's corners but follow it: within 10 % of the amplitude
    x = np.linspace(-math.pi, math.pi, 2001)
    series = sum(float(bk) * np.sin(k * x) for k, bk in enumerate(sawtooth_coefficients(0.65, 10), 1))
    assert np.max(np.abs(series - sawtooth(x, 0.65))) < 0.1
