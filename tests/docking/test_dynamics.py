"""Clohessy-Wiltshire translation and attitude: equilibrium, closed-form drift, autograd input gain."""

from __future__ import annotations

import math

import torch

from tests.docking.helpers import params
from torch_ctrl.systems.docking import dynamics


def test_vbar_hold_point_is_an_equilibrium():
    p = params()
    a, b = dynamics.continuous_matrices(p)
    x = torch.zeros(3, 12, dtype=torch.float64)
    x[:, 0] = torch.tensor([p.hold_x, -10.0, -200.0])   # any point on V-bar, at rest
    assert torch.equal(dynamics.f(x, torch.zeros(3, 6, dtype=torch.float64), a, b),
                       torch.zeros(3, 12, dtype=torch.float64))
    ad, bd = dynamics.discretize(a, b, 1.0)
    y = x.clone()
    for _ in range(1000):
        y = y @ ad.T
    torch.testing.assert_close(y, x, rtol=0, atol=1e-9)


def cw_closed_form(n: float, t: float, x0, y0, z0, xd0, yd0, zd0) -> tuple[float, float, float]:
    """Free-drift Clohessy-Wiltshire solution (x V-bar, z radial towards the Earth)."""
    s, c = math.sin(n * t), math.cos(n * t)
    x = (4 * xd0 / n - 6 * z0) * s - 2 * zd0 / n * c + (6 * n * z0 - 3 * xd0) * t + x0 + 2 * zd0 / n
    y = y0 * c + yd0 / n * s
    z = (2 * xd0 / n - 3 * z0) * c + zd0 / n * s + 4 * z0 - 2 * xd0 / n
    return x, y, z


def test_free_drift_matches_closed_form_cw():
    p = params()
    a, b = dynamics.continuous_matrices(p)
    ad, _ = dynamics.discretize(a, b, 2.0)
    init = (-75.0, 0.4, -0.3, 0.002, -0.001, 0.0015)
    x = torch.zeros(1, 12, dtype=torch.float64)
    x[0, [0, 1, 2, 6, 7, 8]] = torch.tensor(init, dtype=torch.float64)
    for _ in range(1500):                     # 3000 s, about half an orbit
        x = x @ ad.T
    want = cw_closed_form(p.orbit_rate, 3000.0, *init)
    torch.testing.assert_close(x[0, :3], torch.tensor(want, dtype=torch.float64), rtol=1e-9,
                               atol=1e-8)
    assert abs(want[0] - init[0]) > 1.0       # the drift is not trivial


def test_input_gain_by_autograd_is_thrust_over_mass():
    p = params()
    a, b = dynamics.continuous_matrices(p)
    x = torch.zeros(2, 12, dtype=torch.float64)
    u = torch.zeros(2, 6, dtype=torch.float64, requires_grad=True)
    (g,) = torch.autograd.grad(dynamics.f(x, u, a, b)[:, 7].sum(), u)   # y_dd
    torch.testing.assert_close(g[:, 1], torch.full((2,), 1 / p.mass, dtype=torch.float64))
    assert torch.count_nonzero(g[:, [0, 2, 3, 4, 5]]) == 0
