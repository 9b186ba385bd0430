"""``GoalPeaked`` (cFVI's value, eq. 14): for any weights the value peaks at the goal, at the
learned ``V*``, with a zero gradient there, strictly with ``eps > 0``; periodic dimensions wrap;
bad arguments are refused."""

from __future__ import annotations

import math

import pytest
import torch

from torch_ctrl.approximators.goal_peaked import GoalPeaked
from torch_ctrl.systems.cartpole import CartPole
from torch_ctrl.systems.pendulum import Pendulum

PLANTS = {"pendulum": Pendulum(), "cartpole": CartPole()}


def shaken(plant, P: int, seed: int, eps: float = 1e-3) -> GoalPeaked:
    """Random weights: the default start, then each weight moved by a normal draw (scale 1, so
    that ``L(z)`` is far from anything the start would give), and a random peak per learner."""
    value = GoalPeaked(P, plant.state_low, plant.state_high, plant.goal_state, hidden=(16, 16),
                       periodic=plant.periodic, eps=eps, learn_peak=True)
    value.reset_parameters([torch.Generator().manual_seed(seed + i) for i in range(P)])
    g = torch.Generator().manual_seed(10_000 + seed)
    with torch.no_grad():
        for p in value.parameters():
            p.add_(torch.randn(p.shape, generator=g, dtype=p.dtype))
    return value.double()


def states(plant, P: int, N: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    low = torch.tensor(plant.state_low, dtype=torch.float64)
    high = torch.tensor(plant.state_high, dtype=torch.float64)
    return low + (high - low) * torch.rand(P, N, len(low), generator=g, dtype=torch.float64)


def at_goal(plant, P: int) -> torch.Tensor:
    return torch.tensor(plant.goal_state, dtype=torch.float64).expand(P, 1, -1).clone()


@pytest.mark.parametrize("name", sorted(PLANTS))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_value_peaks_at_the_goal_for_random_weights(name, seed):
    plant = PLANTS[name]
    assert plant.goal_state == (0.0,) * plant.state_dim
    P, eps = 3, 1e-3
    value = shaken(plant, P, seed, eps)
    x = states(plant, P, 500, seed + 50)
    v = value(x)[..., 0].detach()
    goal = at_goal(plant, P).requires_grad_(True)
    v_goal = value(goal)[..., 0]
    (grad,) = torch.autograd.grad(v_goal.sum(), goal)
    v_goal = v_goal.detach()
    assert torch.equal(v_goal, value.peak.detach())                 # V(goal) = V*, exactly
    assert len(set(value.peak.detach().flatten().tolist())) == P    # learners differ
    assert bool((v <= v_goal).all())
    assert grad.abs().max() < 1e-12                                 # a stationary peak
    # strict, by at least eps |z - z*|^2 (the definite part of the form), where x is not the goal
    z = value.factor.encode(x)
    z_goal = value.factor.encode(torch.tensor(plant.goal_state, dtype=torch.float64))
    gap = ((z - z_goal) ** 2).sum(-1)
    assert gap.min() > 1e-6
    assert bool((v_goal - v >= eps * gap * (1 - 1e-9)).all())
    assert bool((v < v_goal).all())
    # the weights were far from trivial: the quadratic form is not just eps |dz|^2
    assert (v_goal - v).max() > 100 * eps * gap.max()


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_the_peak_stays_at_the_goal_after_a_fit_step(name):
    """Whatever a gradient step does to the weights, V(goal) is the (new) V* and the maximum."""
    plant = PLANTS[name]
    value = shaken(plant, 2, 5)
    x = states(plant, 2, 64, 6)
    optimizer = torch.optim.SGD(value.parameters(), lr=0.1)
    for _ in range(3):
        optimizer.zero_grad()
        (value(x)[..., 0] - 1.0).pow(2).mean().backward()      # pull every state up to 1
        optimizer.step()
    v = value(x)[..., 0].detach()
    v_goal = value(at_goal(plant, 2))[..., 0].detach()
    assert torch.equal(v_goal, value.peak.detach())
    assert bool((v < v_goal).all())


def test_without_eps_the_peak_may_be_flat_but_never_exceeded():
    plant = PLANTS["pendulum"]
    value = shaken(plant, 3, 9, eps=0.0)
    x = states(plant, 3, 300, 10)
    assert bool((value(x)[..., 0] <= value.peak.detach()).all())


@pytest.mark.parametrize("name, dim", [("pendulum", 0), ("cartpole", 2)])
def test_a_periodic_dimension_wraps(name, dim):
    plant = PLANTS[name]
    assert plant.periodic[dim] and sum(plant.periodic) == 1
    value = shaken(plant, 3, 3)
    x = states(plant, 3, 50, 4)
    shift = torch.zeros(plant.state_dim, dtype=torch.float64)
    shift[dim] = 2 * math.pi
    v = value(x).detach()
    for k in (1, -1, 2):
        assert torch.allclose(value(x + k * shift).detach(), v, atol=1e-10, rtol=0), k
    # a non-periodic dimension does not wrap (the test could fail)
    other = next(j for j, p in enumerate(plant.periodic) if not p)
    moved = x.clone()
    moved[..., other] += 0.5
    assert not torch.allclose(value(moved).detach(), v, atol=1e-6)
    # the goal's images under the period are peaks too
    goal = at_goal(plant, 3)
    assert torch.allclose(value(goal + shift)[..., 0], value.peak, atol=1e-12, rtol=0)


def test_learners_are_independent():
    """Learner i's output depends on its own weights only (the population contract)."""
    plant = PLANTS["cartpole"]
    value = shaken(plant, 3, 0)
    x = states(plant, 3, 20, 1)
    before = value(x).detach()
    with torch.no_grad():
        for p in value.parameters():
            p[1].add_(0.3)
    after = value(x).detach()
    assert torch.equal(after[[0, 2]], before[[0, 2]])
    assert not torch.allclose(after[1], before[1])


def test_shapes_and_input_check():
    plant = PLANTS["cartpole"]
    value = shaken(plant, 2, 0)
    assert value(states(plant, 2, 7, 0)).shape == (2, 7, 1)
    assert value.features == 5                       # x, v, cos theta, sin theta, omega
    with pytest.raises(Exception):
        value(torch.zeros(2, 7, 3, dtype=torch.float64))   # a 3-D state into a 4-D value


def test_reset_parameters_restores_the_start_and_the_initial_peak():
    plant = PLANTS["pendulum"]
    a = GoalPeaked(2, plant.state_low, plant.state_high, plant.goal_state, hidden=(8,),
                   periodic=plant.periodic, peak=0.75)
    a.reset_parameters([torch.Generator().manual_seed(i) for i in range(2)])
    start = {k: t.clone() for k, t in a.state_dict().items()}
    assert torch.equal(a.peak, torch.full((2, 1), 0.75, dtype=torch.float64))
    with torch.no_grad():
        for p in a.parameters():
            p.add_(1.0)
    a.reset_parameters([torch.Generator().manual_seed(i) for i in range(2)])
    for k, t in a.state_dict().items():
        assert torch.equal(t, start[k]), k
    assert not torch.equal(a.factor.weights[0][0], a.factor.weights[0][1])   # seed per learner


@pytest.mark.parametrize("kwargs, match", [
    ({"out_dim": 2}, "out_dim"),
    ({"goal": [0.0, 0.0, 0.0]}, "goal has 3 entries"),
    ({"goal": [0.0]}, "goal has 1 entries"),
    ({"eps": -1e-3}, "eps"),
])
def test_bad_arguments_are_refused(kwargs, match):
    plant = PLANTS["pendulum"]
    args = {"population": 2, "low": plant.state_low, "high": plant.state_high,
            "goal": list(plant.goal_state), "periodic": plant.periodic, **kwargs}
    with pytest.raises(ValueError, match=match):
        GoalPeaked(**args)
