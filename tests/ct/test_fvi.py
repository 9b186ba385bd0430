"""``ct.fvi``: the cFVI target against a hand roll-out (plain Python, one learner and one state at
a time), its lambda = 0 / 1 limits and failure absorption, the greedy roll-out's states, and the
fit (it lowers the error; a learner not active keeps its weights bit-equal, under Adam too)."""

from __future__ import annotations

import math

import pytest
import torch

from torch_ctrl.approximators.goal_peaked import GoalPeaked
from torch_ctrl.ct.action_cost import action_cost
from torch_ctrl.ct.fvi import FittedValueIteration, value_and_gradient
from torch_ctrl.ct.model import KnownModel
from torch_ctrl.ct.policy import ValueGradientPolicy
from torch_ctrl.systems.pendulum import Pendulum

C, TAU_V, HORIZON = 0.1, 1.0, 4


def random_value(plant, population: int, seed: int, hidden=(8, 8)) -> GoalPeaked:
    """A goal-peaked value with random weights (the default start, then a random shake so that
    no weight keeps its start's structure) and a random peak per learner, float64."""
    value = GoalPeaked(population, plant.state_low, plant.state_high, plant.goal_state,
                       hidden=hidden, periodic=plant.periodic, learn_peak=True)
    gens = [torch.Generator().manual_seed(seed + i) for i in range(population)]
    value.reset_parameters(gens)
    g = torch.Generator().manual_seed(1000 + seed)
    with torch.no_grad():
        for p in value.parameters():
            p.add_(0.5 * torch.randn(p.shape, generator=g, dtype=p.dtype))
    return value.double()


def one_learner(value: GoalPeaked, i: int, plant) -> GoalPeaked:
    """Learner ``i`` of ``value`` as a population of one (its own copy of the weights)."""
    single = GoalPeaked(1, plant.state_low, plant.state_high, plant.goal_state,
                        hidden=[w.shape[-1] for w in value.factor.weights][:-1],
                        periodic=plant.periodic, eps=value.eps, learn_peak=True).double()
    params = dict(value.named_parameters())
    single.load_state_dict({k: (params[k][i:i + 1].detach().clone() if k in params else t)
                            for k, t in value.state_dict().items()})
    return single


def objective(plant, lam: float, failed=None, penalty: float = 0.0,
              cost: bool = True) -> FittedValueIteration:
    policy = ValueGradientPolicy(KnownModel(plant), u_max=plant.u_max, c=C, squash="atan")
    if cost:
        def rate(x, u):
            return plant.reward(x, u) - action_cost(u, plant.u_max, C, "atan")
    else:
        rate = plant.reward
    return FittedValueIteration(policy, plant.integrate, rate, plant.dt, TAU_V, HORIZON, lam,
                                failed=failed, penalty=penalty)


# ---- the hand roll-out: one learner (a population-1 copy), one state, plain Python ----------

def hand_v_and_grad(single: GoalPeaked, x: torch.Tensor) -> tuple[float, torch.Tensor]:
    xg = x.detach().clone().reshape(1, 1, -1).requires_grad_(True)
    v = single(xg)[0, 0, 0]
    (g,) = torch.autograd.grad(v, xg)
    return float(v.detach()), g.reshape(-1)


def hand_action(plant, x: torch.Tensor, dvdx: torch.Tensor) -> torch.Tensor:
    """``u = u_max (2/pi) atan(pi/2 (B^T dV/dx) / c)``, ``B = df/du`` at ``u = 0`` by autograd."""
    B = torch.autograd.functional.jacobian(lambda u: plant.f(x, u),
                                           torch.zeros(plant.action_dim, dtype=torch.float64))
    z = (B.T @ dvdx) / C
    return plant.u_max * (2 / math.pi) * torch.atan(math.pi / 2 * z)


def hand_rate(plant, x: torch.Tensor, u: torch.Tensor, cost: bool = True) -> float:
    """``rho = r - h(u)``, ``h(u) = -(4 c u_max / pi^2) ln cos(pi u / (2 u_max))``."""
    r = float(plant.reward(x, u))
    if not cost:
        return r
    h = sum(-(4 * C * plant.u_max / math.pi ** 2) * math.log(math.cos(math.pi * float(uj)
                                                                      / (2 * plant.u_max)))
            for uj in u)
    return r - h


def hand_rollout(plant, single: GoalPeaked, x0: torch.Tensor, cost: bool = True):
    """States ``x_0 .. x_H``, rates ``rho_0 .. rho_{H-1}``, values ``V(x_0) .. V(x_H)``."""
    xs, rates, values = [x0.clone()], [], []
    for _ in range(HORIZON):
        v, g = hand_v_and_grad(single, xs[-1])
        u = hand_action(plant, xs[-1], g)
        rates.append(hand_rate(plant, xs[-1], u, cost))
        values.append(v)
        xs.append(plant.integrate(xs[-1][None], u[None])[0].detach())
    values.append(hand_v_and_grad(single, xs[-1])[0])
    return xs, rates, values


def hand_lambda_return(rates, values, lam: float, dead_from: int | None = None,
                       penalty: float = 0.0) -> float:
    """``G_H = V(x_H)``, ``G_k = w rho_k + gamma ((1 - lam) V(x_{k+1}) + lam G_{k+1})``; from
    step ``dead_from`` on every rate is ``penalty`` and every value ``tau_v penalty``."""
    gamma = math.exp(-0.02 / TAU_V)
    w = TAU_V * (1 - gamma)
    if dead_from is not None:
        rates = [penalty if k >= dead_from else r for k, r in enumerate(rates)]
        values = [TAU_V * penalty if k >= dead_from else v for k, v in enumerate(values)]
    G = values[HORIZON]
    for k in reversed(range(HORIZON)):
        G = w * rates[k] + gamma * ((1 - lam) * values[k + 1] + lam * G)
    return G


def region_states(plant, P: int, N: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    low = torch.tensor(plant.state_low, dtype=torch.float64)
    high = torch.tensor(plant.state_high, dtype=torch.float64)
    return low + (high - low) * torch.rand(P, N, len(low), generator=g, dtype=torch.float64)


@pytest.mark.parametrize("lam", [0.0, 0.7, 1.0])
def test_target_equals_the_hand_lambda_return(lam):
    plant = Pendulum()
    assert plant.dt == 0.02
    P, N = 2, 3
    value = random_value(plant, P, seed=3)
    x0 = region_states(plant, P, N, seed=4)
    got = objective(plant, lam).target(value, x0)
    assert got.shape == (P, N) and got.dtype == torch.float64
    gamma = math.exp(-plant.dt / TAU_V)
    w = TAU_V * (1 - gamma)
    for i in range(P):
        single = one_learner(value, i, plant)
        for j in range(N):
            xs, rates, values = hand_rollout(plant, single, x0[i, j])
            want = hand_lambda_return(rates, values, lam)
            assert abs(float(got[i, j]) - want) < 1e-10, (i, j, float(got[i, j]), want)
            if lam == 0.0:          # one-step value iteration
                assert abs(float(got[i, j]) - (w * rates[0] + gamma * values[1])) < 1e-10
            if lam == 1.0:          # the H-step discounted return and the bootstrap at x_H
                ret = sum(gamma ** k * w * rates[k] for k in range(HORIZON))
                assert abs(float(got[i, j]) - (ret + gamma ** HORIZON * values[HORIZON])) < 1e-10
    # the roll-out did something: the greedy action is not 0 everywhere and the rates differ
    assert len({round(r, 6) for r in rates}) > 1


def test_target_without_action_cost_uses_the_plain_reward():
    """The reward rate is what the objective is given: without ``h(u)`` the target is the hand
    return of ``r`` alone (and differs from the one with the cost)."""
    plant = Pendulum()
    value = random_value(plant, 1, seed=8)
    x0 = region_states(plant, 1, 2, seed=9)
    plain = objective(plant, 0.5, cost=False).target(value, x0)
    costly = objective(plant, 0.5).target(value, x0)
    single = one_learner(value, 0, plant)
    for j in range(2):
        _, rates, values = hand_rollout(plant, single, x0[0, j], cost=False)
        assert abs(float(plain[0, j]) - hand_lambda_return(rates, values, 0.5)) < 1e-10
    assert bool((costly < plain).all())                     # h(u) > 0 where u != 0


@pytest.mark.parametrize("lam", [0.0, 0.6, 1.0])
def test_a_failed_state_absorbs_the_roll_out_with_the_penalty(lam):
    """Over-rotation at |theta| > 0.6 here: a state failed at the start is worth ``tau_v
    penalty``; one that fails within the horizon has the penalty's rate and value from its
    failure on; one that does not fail is the plain lambda-return."""
    plant = Pendulum(over_rotation=0.6)
    penalty = -3.0
    value = random_value(plant, 2, seed=11)
    x0 = torch.tensor([[[0.7, 0.0], [0.55, 3.5], [-0.1, 0.2]],
                       [[-0.9, 1.0], [-0.57, -3.0], [0.1, -0.3]]], dtype=torch.float64)
    got = objective(plant, lam, failed=plant.failed, penalty=penalty).target(value, x0)
    dead_steps = set()
    for i in range(2):
        single = one_learner(value, i, plant)
        for j in range(3):
            xs, rates, values = hand_rollout(plant, single, x0[i, j])
            dead = [k for k, x in enumerate(xs) if abs(float(x[0])) > 0.6]
            d = dead[0] if dead else None
            dead_steps.add(d)
            want = hand_lambda_return(rates, values, lam, d, penalty)
            assert abs(float(got[i, j]) - want) < 1e-10, (i, j, d, float(got[i, j]), want)
            if d == 0:
                assert abs(float(got[i, j]) - TAU_V * penalty) < 1e-12
    # the cases above happened: failed at the start, failed within the horizon, never failed
    assert 0 in dead_steps and None in dead_steps
    assert any(d is not None and 0 < d <= HORIZON for d in dead_steps), dead_steps


def test_rollout_states_are_the_greedy_model_steps():
    plant = Pendulum()
    value = random_value(plant, 2, seed=5)
    x0 = region_states(plant, 2, 3, seed=6)
    obj = objective(plant, 0.5)
    states = obj.rollout(value, x0, steps=3)
    assert states.shape == (2, 3 * 4, 2)
    for i in range(2):
        single = one_learner(value, i, plant)
        for j in range(3):
            xs, _, _ = hand_rollout(plant, single, x0[i, j])
            for k in range(4):
                assert torch.allclose(states[i, k * 3 + j], xs[k], atol=1e-12, rtol=0), (i, j, k)


def test_value_and_gradient_matches_finite_differences():
    plant = Pendulum()
    value = random_value(plant, 2, seed=2)
    x = region_states(plant, 2, 5, seed=1)
    v, g = value_and_gradient(value, x)
    assert v.shape == (2, 5) and g.shape == (2, 5, 2) and not v.requires_grad
    h = 1e-6
    for d in range(2):
        e = torch.zeros(2, dtype=torch.float64)
        e[d] = h
        fd = (value(x + e)[..., 0] - value(x - e)[..., 0]).detach() / (2 * h)
        assert torch.allclose(g[..., d], fd, atol=1e-6)


def test_objective_refuses_a_bad_horizon_or_lambda():
    plant = Pendulum()
    policy = ValueGradientPolicy(KnownModel(plant), u_max=plant.u_max, c=C)
    with pytest.raises(ValueError, match="horizon"):
        FittedValueIteration(policy, plant.integrate, plant.reward, 0.02, 1.0, 0, 0.5)
    for lam in (-0.1, 1.5):
        with pytest.raises(ValueError, match="lambda"):
            FittedValueIteration(policy, plant.integrate, plant.reward, 0.02, 1.0, 3, lam)


# ---- the fit ---------------------------------------------------------------------------------

def quadratic_target(x: torch.Tensor) -> torch.Tensor:
    """A value a goal-peaked form can represent exactly: ``0.5 - (1 - cos theta) - 0.05 w^2``."""
    return 0.5 - (1 - torch.cos(x[..., 0])) - 0.05 * x[..., 1] ** 2


def mse(value, x, target) -> torch.Tensor:
    with torch.no_grad():
        return ((value(x)[..., 0] - target) ** 2).mean(1)


def fit_setup(P=3, N=256, seed=0):
    plant = Pendulum()
    value = random_value(plant, P, seed=seed, hidden=(8,))
    x = region_states(plant, P, N, seed=seed + 100)
    return plant, value, x, quadratic_target(x)


def gens(P, seed=7):
    return [torch.Generator().manual_seed(seed + i) for i in range(P)]


@pytest.mark.parametrize("opt", ["adam", "sgd"])
def test_fit_lowers_the_error_and_an_inactive_learner_keeps_its_weights(opt):
    plant, value, x, target = fit_setup()
    make = {"adam": lambda ps: torch.optim.Adam(ps, lr=0.02),
            "sgd": lambda ps: torch.optim.SGD(ps, lr=0.001, momentum=0.9)}[opt]
    optimizer = make(value.parameters())
    obj = objective(plant, 0.5)
    generators = gens(3)
    before = mse(value, x, target)
    # first every learner active: the optimizer builds up momentum for all of them
    obj.fit(value, x, target, optimizer, 3, 64, generators, torch.ones(3, dtype=torch.bool))
    kept = [p.detach().clone() for p in value.parameters()]
    middle = mse(value, x, target)
    active = torch.tensor([True, False, True])
    loss = obj.fit(value, x, target, optimizer, 8, 64, generators, active)
    after = mse(value, x, target)
    assert loss.shape == (3,) and bool(torch.isfinite(loss).all())
    for p, k in zip(value.parameters(), kept):
        assert torch.equal(p[1], k[1])                      # bit-equal, momentum and all
        assert not torch.equal(p[0], k[0]) and not torch.equal(p[2], k[2])
    assert after[1] == middle[1]
    for i in (0, 2):
        assert after[i] < 0.5 * before[i], (i, float(before[i]), float(after[i]))
        assert after[i] < middle[i]
    # the reported loss is the last epoch's mean minibatch error: near the error after the fit
    assert bool((loss[[0, 2]] < 2 * middle[[0, 2]]).all())


def test_fit_of_a_learner_does_not_depend_on_the_others_being_active():
    """Population contract of the fit: learners 0 and 2 end the same whether learner 1 is
    active or not (each its own error, order and Adam moments)."""
    ends = []
    for active in ([True, True, True], [True, False, True]):
        plant, value, x, target = fit_setup(seed=4)
        optimizer = torch.optim.Adam(value.parameters(), lr=0.02)
        objective(plant, 0.5).fit(value, x, target, optimizer, 2, 64, gens(3),
                                  torch.tensor(active))
        ends.append([p.detach().clone() for p in value.parameters()])
    for a, b in zip(*ends):
        assert torch.allclose(a[[0, 2]], b[[0, 2]], atol=1e-12, rtol=0)
        assert not torch.equal(a[1], b[1])


def test_fit_minibatch_order_is_each_learners_own_generator():
    """The same seed gives the same fit; another seed for learner 1 only changes learner 1."""
    ends = []
    for seeds in ([7, 8, 9], [7, 8, 9], [7, 50, 9]):
        plant, value, x, target = fit_setup(N=128, seed=6)
        optimizer = torch.optim.SGD(value.parameters(), lr=0.05)
        objective(plant, 0.5).fit(value, x, target, optimizer, 1, 32,
                                  [torch.Generator().manual_seed(s) for s in seeds],
                                  torch.ones(3, dtype=torch.bool))
        ends.append([p.detach().clone() for p in value.parameters()])
    for a, b, c in zip(*ends):
        assert torch.equal(a, b)
        assert torch.allclose(a[[0, 2]], c[[0, 2]], atol=1e-12, rtol=0)
    assert any(not torch.allclose(a[1], c[1]) for a, _, c in zip(*ends))
