"""The LQR start (``init=lqr``, torch_ctrl/classic/lqr.py): the Riccati solution against closed
forms and its own residual, the start's value and fit, and the one thing it is for: the greedy
policy on the start alone holds the cart-pole upright, where the zero start drops it."""

import math
import sys
from pathlib import Path

import pytest
import torch

from tests.conftest import make_cfg
from torch_ctrl.classic import lqr
from torch_ctrl.classic.riccati import solve_care
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import _ct_build as build
from torch_ctrl.experiments import _plant, ct

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import cartpole_lqr_start as start_benchmark  # noqa: E402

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


def held_up(cfg) -> float:
    """Fraction of 16 near-upright starts (``|theta| <= 0.2``, ``|omega| <= 0.5``) that the
    greedy policy on the run's start holds up and on the track for 10 s."""
    trainer, _ = ct.build_run(cfg)
    return start_benchmark.held(trainer.learner.value, trainer.policy, trainer.plant,
                                (0.2, 0.5), starts=16, steps=500)


def test_the_lqr_start_alone_holds_the_cartpole_upright():
    assert held_up(make_cfg(*CARTPOLE)) >= 0.9
    assert held_up(make_cfg(*CARTPOLE, "init=zero")) == 0.0    # falls within seconds


def test_an_mlp_value_is_fitted_to_the_pendulum_start():
    cfg = make_cfg("init=lqr", "approximator=mlp", "population=2")
    plant = _plant.build_plant(cfg)
    value = build.build_approximator(cfg.approximator, 2, plant.state_low, plant.state_high,
                                     plant.periodic, 1, build.generators(0, 2), torch.float64,
                                     torch.device("cpu"))
    assert build.lqr_start(_plant.with_lqr_floor(cfg, plant), plant, value) < 0.05
    up = torch.zeros(2, 1, 2, dtype=torch.float64)
    assert value(up)[:, 0, 0].tolist() == pytest.approx([cfg.learner.tau_v] * 2, abs=0.02)


def test_a_gym_plant_cannot_start_as_lqr():
    cfg = make_cfg("env=gym", "env.id=Pendulum-v1", "model=affine", "init=lqr")
    with pytest.raises(ConfigError, match=r"init.kind=lqr: plant .*\(Pendulum-v1\): f is "
                                          r"missing"):
        ct.validate(cfg)
