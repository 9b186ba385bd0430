"""The grid HJB solver against a closed-form discounted LQR value, the pendulum's own structure
(symmetry, upright value, grid convergence, the return of its greedy policy) and bad input."""

from __future__ import annotations

import math

import pytest
import torch

from torch_ctrl.classic import hjb_grid
from torch_ctrl.classic.riccati import solve_care
from torch_ctrl.ct.action_cost import action_cost
from torch_ctrl.systems.pendulum import Pendulum

f64 = dict(dtype=torch.float64)
TAU = 1.0

# the double integrator x_dot = (v, u), reward -(x^2 + v^2), clip cost c u^2 / (2 u_max): the
# LQ problem max int e^{-t/tau} -(x^T Q x + R u^2) dt with Q = I, R = c / (2 u_max) = 1 (u_max
# large enough that |u| = |(P x)_1| / R < 5 on the box is never near the bound)
C, U_MAX = 40.0, 20.0
R = C / (2 * U_MAX)


def double_integrator(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    return torch.stack([x[..., 1], u[..., 0]], -1)


def lq_rho(x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    return -(x ** 2).sum(-1) - action_cost(u, U_MAX, C, "clip")


def lq_riccati() -> torch.Tensor:
    """``P`` of the exact value ``V = -x^T P x``: the discounted CARE
    ``A^T P + P A - P / tau - P B R^-1 B^T P + Q = 0``, i.e. the CARE of ``A - I / (2 tau)``."""
    a = torch.tensor([[0.0, 1.0], [0.0, 0.0]], **f64)
    b = torch.tensor([[0.0], [1.0]], **f64)
    p = solve_care(a - torch.eye(2, **f64) / (2 * TAU), b, torch.eye(2, **f64),
                   torch.tensor([[R]], **f64))
    residual = a.T @ p + p @ a - p / TAU - p @ b @ b.T @ p / R + torch.eye(2, **f64)
    assert residual.abs().max() < 1e-10
    return p


def box(half: float, n: int) -> torch.Tensor:
    axis = torch.linspace(-half, half, n, **f64)
    return torch.stack(torch.meshgrid(axis, axis, indexing="ij"), -1)


def test_lq_value_matches_the_discounted_riccati_solution_and_converges_with_the_grid():
    """On the interior box |x|, |v| <= 0.5 of [-2, 2]^2 (optimal paths from it stay inside, so
    the border clamp does not reach it) the error is the interpolation's, O(dx^2 / h) plus the
    trapezoid's O(h^2): measured 8.8e-3 at 81^2 and 2.6e-3 at 161^2 nodes (h = 0.1), against
    values down to -0.65 there. The bounds leave 1.5x; halving dx must cut the error by 2."""
    p = lq_riccati()
    x = box(0.5, 21)
    exact = -torch.einsum("...i,ij,...j->...", x, p, x)
    errors = []
    for n in (81, 161):
        g = hjb_grid.solve(double_integrator, lq_rho, [-2.0, -2.0], [2.0, 2.0], [False, False],
                           U_MAX, TAU, step=0.1, points=(n, n))
        assert g.residual <= 1e-7 and g.values.shape == (n, n)
        assert abs(float(g(torch.zeros(2, **f64)))) < 1e-6     # V(0) = 0, a node
        errors.append(float((g(x) - exact).abs().max()))
        # the greedy action at the interior nodes: the LQR law u = -(P x)_1 / R, |u| <= 0.7
        # there (measured within 0.063 and 0.055: the grid's gradient error)
        nodes = torch.stack(torch.meshgrid(*g.axes, indexing="ij"), -1)
        inside = (nodes.abs() <= 0.5).all(-1)
        lqr = -(nodes @ p[1]) / R
        assert (g.policy - lqr)[inside].abs().max() < 0.1
    assert errors[0] < 0.013 and errors[1] < 0.004
    assert errors[1] < errors[0] / 2


@pytest.fixture(scope="module")
def pendulum() -> tuple[Pendulum, hjb_grid.RewardRate]:
    plant = Pendulum()
    return plant, lambda x, u: plant.reward(x, u) - action_cost(u, plant.u_max, 0.1, "atan")


def solve_pendulum(pendulum, n: int, **kwargs) -> hjb_grid.GridValue:
    plant, rho = pendulum
    return hjb_grid.solve(plant.f, rho, plant.state_low, plant.state_high, plant.periodic,
                          plant.u_max, TAU, points=(n, n + 1), **kwargs)


@pytest.fixture(scope="module")
def solutions(pendulum) -> dict[int, hjb_grid.GridValue]:
    """The pendulum on 64 x 65, 128 x 129 and 256 x 257 nodes (0.1, 0.3, 1.7 s)."""
    return {n: solve_pendulum(pendulum, n) for n in (64, 128, 256)}


def test_pendulum_value_peaks_upright_at_one_and_is_symmetric(solutions):
    g = solutions[128]
    gamma = math.exp(-0.05 / TAU)
    assert g.residual <= 1e-7 and g.iterations < 200
    # upright at rest with u = 0 stays there: V = tau_v cos 0 = 1, the most any state has; the
    # iterates rise to the fixed point, so V is below it by at most residual / (1 - gamma)
    top = float(g(torch.zeros(2, **f64)))
    assert 1 - g.residual / (1 - gamma) - 1e-12 <= top <= 1 + 1e-12
    i, j = divmod(int(g.values.argmax()), g.values.shape[1])
    assert abs(float(g.axes[0][i])) <= g.axes[0][1] - g.axes[0][0]
    assert abs(float(g.axes[1][j])) <= g.axes[1][1] - g.axes[1][0]
    assert float(g.values.min()) > -TAU * 1.05        # cos >= -1, small action costs
    # (theta, omega, u) -> (-theta, -omega, -u) maps the pendulum onto itself, and the grid too
    n0 = g.values.shape[0]
    mirrored = g.values[torch.remainder(-torch.arange(n0), n0)].flip(1)
    assert (g.values - mirrored).abs().max() < 1e-9
    asymmetry = (g.policy + g.policy[torch.remainder(-torch.arange(n0), n0)].flip(1)).abs()
    asymmetry[0, g.values.shape[1] // 2] = 0    # at the bottom at rest, either swing is best
    assert asymmetry.max() < 0.05


def test_pendulum_value_is_periodic_in_theta(solutions):
    g = solutions[128]
    x = torch.stack([torch.linspace(-3 * math.pi, 3 * math.pi, 301, **f64),
                     torch.linspace(-3.0, 3.0, 301, **f64)], -1)
    turn = torch.tensor([2 * math.pi, 0.0], **f64)
    assert (g(x) - g(x + turn)).abs().max() < 1e-9
    # no seam at theta = +-pi: the interpolation wraps between the last node and the first
    seam = torch.tensor([[math.pi - 1e-9, 1.0], [-math.pi, 1.0]], **f64)
    assert abs(float(g(seam).diff())) < 1e-7
    assert g(x.reshape(7, 43, 2)).shape == (7, 43)


def test_pendulum_value_converges_as_the_grid_is_refined(solutions):
    """Mean |V_n - V_2n| on |omega| <= 2.5 (the border clamp's margin): measured 2.1e-2 (64 vs
    128) and 4.6e-3 (128 vs 256), second order. The sup norm converges slower (0.13, 0.08): the
    value is steep at the edge of the region where |u| <= 5 can hold the pendulum up
    (|theta| ~ 0.53 at rest), so it is not asserted."""
    theta = torch.linspace(-math.pi, math.pi, 241, **f64)[:-1]
    omega = torch.linspace(-2.5, 2.5, 201, **f64)
    x = torch.stack(torch.meshgrid(theta, omega, indexing="ij"), -1)
    coarse = (solutions[64](x) - solutions[128](x)).abs().mean()
    fine = (solutions[128](x) - solutions[256](x)).abs().mean()
    assert fine < 0.007 and coarse < 0.03
    assert fine < coarse / 3


def test_pendulum_greedy_policy_earns_its_value(pendulum, solutions):
    """The one-step greedy policy of the 128 x 129 solution (fine action search), run for 15 s
    in the solver's own discrete model (RK4 over h, omega clamped to the box), earns the
    solution's value at its start to the grid's accuracy (measured within 4e-3)."""
    plant, rho = pendulum
    g = solutions[128]
    h = 0.05
    gamma = math.exp(-h / TAU)
    mass = -TAU * math.expm1(-h / TAU)
    w1 = (TAU * mass - TAU * h * gamma) / h
    w0 = mass - w1
    u = plant.u_max * torch.linspace(-1, 1, 403, **f64)[1:-1, None]
    starts = torch.tensor([[math.pi, 0.0], [1.0, 0.0], [0.3, -1.0], [-2.0, 2.0]], **f64)
    for start in starts:
        x, earned, discount = start, 0.0, 1.0
        for _ in range(300):
            xs = x.expand(u.shape[0], 2)
            k1 = plant.f(xs, u)
            k2 = plant.f(xs + h / 2 * k1, u)
            k3 = plant.f(xs + h / 2 * k2, u)
            x_next = xs + h / 6 * (k1 + 2 * k2 + 2 * k3 + plant.f(xs + h * k3, u))
            x_next[:, 1].clamp_(-plant.omega_max, plant.omega_max)
            reward = w0 * rho(xs, u) + w1 * rho(x_next, u)
            best = int((reward + gamma * g(x_next)).argmax())
            earned += discount * float(reward[best])
            discount *= gamma
            x = x_next[best]
        assert earned == pytest.approx(float(g(start)), abs=0.01)


GOOD = dict(f=double_integrator, rho=lq_rho, low=[-1.0, -1.0], high=[1.0, 1.0],
            periodic=[False, False], u_max=1.0, tau_v=1.0, points=(5, 5))


@pytest.mark.parametrize("bad, name", [
    (dict(high=[1.0]), "high"), (dict(periodic=[False]), "periodic"),
    (dict(points=(5, 5, 5)), "points"), (dict(points=(1, 5)), "points"),
    (dict(low=[], high=[], periodic=[], points=()), "low"),
    (dict(low=[1.0, -1.0]), "low"), (dict(step=0.0), "step"), (dict(step=-0.1), "step"),
    (dict(tau_v=0.0), "tau_v"), (dict(tau_v=-1.0), "tau_v"), (dict(u_max=0.0), "u_max"),
    (dict(tol=0.0), "tol"), (dict(actions=0), "actions"), (dict(refine=-1), "refine"),
    (dict(evaluations=1.5), "evaluations"), (dict(max_iterations=0), "max_iterations")])
def test_bad_input_raises_naming_the_argument(bad, name):
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        hjb_grid.solve(**{**GOOD, **bad})


def test_too_few_iterations_raise():
    with pytest.raises(ValueError, match="max_iterations = 1"):
        hjb_grid.solve(**{**GOOD, "max_iterations": 1, "evaluations": 0})
