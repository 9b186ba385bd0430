"""The LQR start (``init=lqr``, torch_ctrl/classic/lqr.py): the Riccati solution against closed
forms and its own residual, the start's value and fit, and the one thing it is for: the greedy
policy on the start alone holds the cart-pole upright, where the zero start drops it."""

import math

import pytest
import torch

from tests.conftest import make_cfg
from torch_ctrl.classic.riccati import solve_care
from torch_ctrl.classic import lqr
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import _ct_build as build
from torch_ctrl.experiments import _plant, ct

CARTPOLE = ("experiment=cartpole_swingup", "population=4")


def test_solve_care_matches_the_scalar_closed_form_and_its_residual():
    a, b, q, r = 0.7, 2.0, 3.0, 0.5          # 0 = q + 2 a x - x^2 b^2 / r
    x = solve_care(*(torch.tensor([[v]]) for v in (a, b, q, r)))
    assert x.item() == pytest.approx(r * (a + math.sqrt(a * a + q * b * b / r)) / b ** 2)
    gen = torch.Generator().manual_seed(0)
    a = torch.randn(4, 4, generator=gen, dtype=torch.float64)
    b = torch.randn(4, 2, generator=gen, dtype=torch.float64)
    q, r = torch.eye(4, dtype=torch.float64), torch.eye(2, dtype=torch.float64) * 0.1
    x = solve_care(a, b, q, r)
    residual = q + a.T @ x + x @ a - x @ b @ torch.linalg.solve(r, b.T) @ x
    assert residual.abs().max() < 1e-9
    assert torch.linalg.eigvals(a - b @ torch.linalg.solve(r, b.T @ x)).real.max() < 0


def test_solve_care_refuses_an_unstabilisable_plant():
    one = torch.eye(1, dtype=torch.float64)
    with pytest.raises(ValueError, match="stabilisable"):
        solve_care(one, torch.zeros(1, 1, dtype=torch.float64), one, one)


def test_the_start_is_the_clipped_local_value_of_the_cartpole():
    cfg = make_cfg(*CARTPOLE)
    plant = _plant.build_plant(cfg)
    target, p = lqr.lqr_value(plant, cfg.policy.c, cfg.learner.tau_v, 0.0)
    a, b, q, _ = lqr.linearise(plant.f, plant.reward, torch.zeros(4), 1)
    assert q.diagonal().tolist() == pytest.approx([2 * 0.5 / 2.4 ** 2, 0, 1, 0])
    den = 0.5 * (4 / 3 - 0.1 / 1.1)                    # l (4/3 - m_p / M) at upright
    assert b[:, 0].tolist() == pytest.approx([0, (1 + 0.05 / (1.1 * den)) / 1.1, 0,
                                             -1 / (1.1 * den)])
    a_t, r = a - torch.eye(4) / 2, torch.eye(1) * (cfg.policy.c / plant.u_max)
    assert (q + a_t.T @ p + p @ a_t - p @ b @ b.T @ p / r).abs().max() < 1e-6   # terms ~ 300
    up = torch.zeros(1, 4, dtype=torch.float64)
    assert target(up).item() == pytest.approx(cfg.learner.tau_v)     # tau_v r*
    turned = up.clone()
    turned[0, 2] = 2 * math.pi                                         # periodic: the same
    assert target(turned).item() == pytest.approx(target(up).item())
    hanging = torch.tensor([[0.0, 0.0, math.pi, 0.0]], dtype=torch.float64)
    assert target(hanging).item() == 0.0                               # clipped at the floor


def greedy_t_up(cfg, steps: int) -> torch.Tensor:
    """Seconds up of greedy trials (no learning, no noise) from 16 near-upright starts."""
    trainer, _ = ct.build_run(cfg)
    value, policy = trainer.learner.value, trainer.policy
    gen = torch.Generator().manual_seed(1)
    x = torch.zeros(16, 4, dtype=torch.float64)
    x[:, 2] = (torch.rand(16, generator=gen, dtype=torch.float64) * 2 - 1) * 0.2
    x[:, 3] = (torch.rand(16, generator=gen, dtype=torch.float64) * 2 - 1) * 0.5
    x = x.reshape(cfg.population, -1, 4).to(trainer.env.x.dtype)      # 4 learners, 4 starts
    up = torch.zeros(x.shape[:2], dtype=torch.float64)
    plant = _plant.build_plant(cfg)
    alive = torch.ones(x.shape[:2], dtype=torch.bool)
    for _ in range(steps):
        with torch.enable_grad():
            xr = x.requires_grad_(True)
            (grad_x,) = torch.autograd.grad(value(xr).sum(), xr)
        u = policy.act(x.reshape(-1, 4), grad_x.reshape(-1, 4)).reshape(*x.shape[:2], 1)
        x = plant.integrate(x.detach(), u)
        alive &= ~plant.failed(x)
        up += (alive & plant.goal(x)).double() * plant.dt
    return up.flatten()


def test_the_lqr_start_alone_holds_the_cartpole_upright():
    held = greedy_t_up(make_cfg(*CARTPOLE), 500)                       # 10 s
    assert (held >= 10.0 - 1e-9).double().mean() >= 0.9, held
    dropped = greedy_t_up(make_cfg(*CARTPOLE, "init=zero"), 500)
    assert dropped.max() < 7.0, dropped       # falls (and swings through the top now and then)


def test_an_mlp_value_is_fitted_to_the_pendulum_start():
    cfg = make_cfg("init=lqr", "approximator=mlp", "population=2")
    plant = _plant.build_plant(cfg)
    value = build.build_approximator(cfg.approximator, 2, plant.state_low, plant.state_high,
                                     plant.periodic, 1, build.generators(0, 2), torch.float64,
                                     torch.device("cpu"))
    assert build.lqr_start(cfg, plant, value) < 0.05
    up = torch.zeros(2, 1, 2, dtype=torch.float64)
    assert value(up)[:, 0, 0].tolist() == pytest.approx([cfg.learner.tau_v] * 2, abs=0.02)


def test_a_gym_plant_cannot_start_as_lqr():
    cfg = make_cfg("env=gym", "env.id=Pendulum-v1", "model=affine", "init=lqr")
    with pytest.raises(ConfigError, match=r"init.kind=lqr: plant .*\(Pendulum-v1\): f is "
                                          r"missing"):
        ct.validate(cfg)
