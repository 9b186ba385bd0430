"""Riccati solvers and sampled-data discretisations against closed forms and their equations."""

from __future__ import annotations

import math

import pytest
import torch

from torch_ctrl.classic import riccati

f64 = dict(dtype=torch.float64)


def scalar(v: float) -> torch.Tensor:
    return torch.tensor([[v]], **f64)


def test_scalar_dare_matches_its_quadratic():
    """Scalar DARE: b^2 x^2 + (r (1 - a^2) - q b^2) x - q r = 0, positive root (unstable a)."""
    a, b, q, r = 1.2, 0.5, 2.0, 0.3
    lin = r * (1 - a * a) - q * b * b
    x_exact = (-lin + math.sqrt(lin * lin + 4 * b * b * q * r)) / (2 * b * b)
    x = riccati.solve_dare(scalar(a), scalar(b), scalar(q), scalar(r))
    assert x.item() == pytest.approx(x_exact, rel=1e-12)


def test_dare_with_cross_term_satisfies_its_equation_and_stabilises():
    g = torch.Generator().manual_seed(0)
    a = torch.randn(3, 3, generator=g, **f64) * 0.9
    b = torch.randn(3, 2, generator=g, **f64)
    m = torch.randn(5, 5, generator=g, **f64)
    w = m @ m.T + 0.1 * torch.eye(5, **f64)     # [[Q, S], [S^T, R]] positive definite
    q, s, r = w[:3, :3], w[:3, 3:], w[3:, 3:]
    k, x = riccati.dlqr(a, b, q, r, s)
    resid = (a.T @ x @ a - (a.T @ x @ b + s) @ torch.linalg.solve(r + b.T @ x @ b,
                                                                  b.T @ x @ a + s.T) + q - x)
    assert resid.abs().max() < 1e-9 * x.abs().max()
    assert torch.linalg.eigvals(a - b @ k).abs().max() < 1


def test_dare_without_stabilising_solution_raises():
    with pytest.raises(ValueError, match="no convergence"):
        riccati.solve_dare(scalar(2.0), scalar(0.0), scalar(1.0), scalar(1.0), max_iter=20)


def test_zoh_cost_of_an_integrator_is_closed_form():
    """x_d = u held: integral_0^dt (x + t u)^2 + r u^2 = x^2 dt + x u dt^2 + u^2 (dt^3/3 + r dt)."""
    dt, r = 0.7, 0.2
    a_d, b_d, q_d, r_d, s_d = riccati.zoh_cost(scalar(0.0), scalar(1.0), scalar(1.0),
                                               scalar(r), dt)
    assert (a_d.item(), b_d.item()) == pytest.approx((1.0, dt), rel=1e-12)
    assert q_d.item() == pytest.approx(dt, rel=1e-12)
    assert s_d.item() == pytest.approx(dt ** 2 / 2, rel=1e-12)
    assert r_d.item() == pytest.approx(dt ** 3 / 3 + r * dt, rel=1e-12)


def test_zoh_noise_of_a_double_integrator_is_closed_form():
    """White acceleration of density q: Q_d = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]."""
    dt, q = 1.5, 0.3
    a = torch.tensor([[0.0, 1.0], [0.0, 0.0]], **f64)
    qc = torch.tensor([[0.0, 0.0], [0.0, q]], **f64)
    a_d, q_d = riccati.zoh_noise(a, qc, dt)
    assert torch.allclose(a_d, torch.tensor([[1.0, dt], [0.0, 1.0]], **f64), rtol=0, atol=1e-14)
    exact = q * torch.tensor([[dt ** 3 / 3, dt ** 2 / 2], [dt ** 2 / 2, dt]], **f64)
    assert torch.allclose(q_d, exact, rtol=1e-12, atol=0)


@pytest.mark.parametrize("q12", [0.0, 210.0])
def test_sampled_lqr_of_double_integrator_tends_to_the_continuous_closed_form(q12):
    """m x_dd = u, Q = [[q1, q12], [q12, q2]], R = r:
    K = (sqrt(q1/r), sqrt((2 m sqrt(q1 r) + q2)/r)), independent of q12 (x x_d = d(x^2/2)/dt
    only adds a boundary term). Sampled at dt -> 0."""
    m, q1, q2, r = 20000.0, 42.0, 4200.0, 6.6e-5
    a = torch.tensor([[0.0, 1.0], [0.0, 0.0]], **f64)
    b = torch.tensor([[0.0], [1.0 / m]], **f64)
    q = torch.tensor([[q1, q12], [q12, q2]], **f64)
    exact = torch.tensor([math.sqrt(q1 / r), math.sqrt((2 * m * math.sqrt(q1 * r) + q2) / r)],
                         **f64)
    k, _ = riccati.dlqr(*riccati.zoh_cost(a, b, q, scalar(r), 1e-3))
    assert torch.allclose(k[0], exact, rtol=2e-3, atol=0)
    k_coarse, _ = riccati.dlqr(*riccati.zoh_cost(a, b, q, scalar(r), 1.0))
    assert not torch.allclose(k_coarse[0], exact, rtol=2e-3, atol=0)  # sampling matters at 1 s


def test_kalman_gain_of_a_random_walk_is_closed_form():
    """x+ = x + w, y = x + v: P = (Q + sqrt(Q^2 + 4 Q R)) / 2, L = P / (P + R)."""
    qn, rn = 0.2, 1.5
    gain, p = riccati.kalman_gain(scalar(1.0), scalar(1.0), scalar(qn), scalar(rn))
    p_exact = (qn + math.sqrt(qn * qn + 4 * qn * rn)) / 2
    assert p.item() == pytest.approx(p_exact, rel=1e-12)
    assert gain.item() == pytest.approx(p_exact / (p_exact + rn), rel=1e-12)


def test_kalman_gain_satisfies_the_filter_riccati_equation():
    a = torch.tensor([[1.0, 1.0], [0.0, 1.0]], **f64)
    c = torch.tensor([[1.0, 0.0]], **f64)
    qn = 1e-3 * torch.tensor([[1 / 3, 1 / 2], [1 / 2, 1.0]], **f64)
    rn = scalar(0.05)
    gain, p = riccati.kalman_gain(a, c, qn, rn)
    s = c @ p @ c.T + rn
    resid = a @ p @ a.T - a @ p @ c.T @ torch.linalg.solve(s, c @ p @ a.T) + qn - p
    assert resid.abs().max() < 1e-12 * p.abs().max()
    assert torch.allclose(gain, p @ c.T @ torch.linalg.inv(s), rtol=1e-12, atol=0)
    # the a-posteriori error dynamics (I - L C) A are stable
    assert torch.linalg.eigvals((torch.eye(2, **f64) - gain @ c) @ a).abs().max() < 1
