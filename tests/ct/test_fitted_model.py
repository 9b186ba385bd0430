"""The control-affine model fitted to transitions (ct/fitted_model.py) and its replay buffer
(ct/replay.py): it recovers a known plant's gain, its members disagree away from the data,
each learner uses only its own generator and data, and the buffer keeps what it should."""

from __future__ import annotations

import pytest
import torch

from torch_ctrl.ct.fitted_model import FittedModel
from torch_ctrl.ct.replay import ReplayBuffer
from torch_ctrl.systems.pendulum import Pendulum
from torch_ctrl.systems.plant import rk4


def transitions(plant, seeds: list[int], n: int) -> ReplayBuffer:
    """``n`` transitions per learner from uniform states and actions of ``plant`` (RK4 over its
    ``dt``), learner ``i`` drawing from ``seeds[i]``."""
    low = torch.tensor(plant.state_low, dtype=torch.float64)
    high = torch.tensor(plant.state_high, dtype=torch.float64)
    buf = ReplayBuffer(len(seeds), n, plant.state_dim, plant.action_dim, torch.float64,
                       torch.device("cpu"))
    gens = [torch.Generator().manual_seed(s) for s in seeds]
    x = torch.stack([low + (high - low) * torch.rand(n, len(low), generator=g,
                                                     dtype=torch.float64) for g in gens])
    u = torch.stack([plant.u_max * (2 * torch.rand(n, 1, generator=g, dtype=torch.float64) - 1)
                     for g in gens])
    x_next = rk4(plant.f, x, u, plant.dt)
    r = plant.reward(x, u)
    for k in range(n):
        buf.add(x[:, k], u[:, k], r[:, k], x_next[:, k], torch.ones(len(seeds), dtype=torch.bool))
    return buf


def model(plant, P: int, seeds: list[int], members: int = 3,
          integrator: str = "euler") -> FittedModel:
    return FittedModel(P, members, plant.state_low, plant.state_high, plant.periodic,
                       plant.action_dim, plant.u_max, plant.dt, [32, 32], integrator,
                       [torch.Generator().manual_seed(s) for s in seeds], torch.float64,
                       torch.device("cpu"))


@pytest.mark.learning
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_the_fitted_model_recovers_the_pendulums_dynamics_and_is_unsure_off_its_data(integrator):
    plant = Pendulum()
    buf = transitions(plant, [0, 1], 3000)
    m = model(plant, 2, [0, 1], integrator=integrator)
    gens = [torch.Generator().manual_seed(s) for s in (10, 11)]
    opt = torch.optim.Adam(m.parameters(), lr=3e-3)
    first = m.error(buf.sample(gens, 512, fit=False))
    m.fit(buf, opt, 1500, 256, gens)
    held_out = m.error(buf.sample(gens, 512, fit=False))
    assert bool((held_out < 0.02 * first).all()), (first, held_out)
    # on fresh states of the region: the gain df/du of eq. 5.2, (0, 1 / (m l^2)) everywhere,
    # within 5%, and the drift f(x, 0) within 5% RMS of its own RMS
    fresh = transitions(plant, [7, 8], 256).data["x"]
    a = torch.zeros_like(fresh)
    a[..., 1] = 1.0
    exact = 1.0 / (plant.mass * plant.length ** 2)
    gain = m.gain_vjp(fresh, a)[..., 0]
    assert float(((gain - exact).abs() / exact).max()) < 0.05
    zero = torch.zeros(*fresh.shape[:-1], 1, dtype=fresh.dtype)
    with torch.no_grad():
        drift, true = m.predict(fresh, zero), plant.f(fresh, zero)
    rel = ((drift - true) ** 2).mean((1, 2)).sqrt() / (true ** 2).mean((1, 2)).sqrt()
    assert bool((rel < 0.05).all()), rel
    x = buf.sample(gens, 256)["x"]
    # the members agree on the data and disagree far outside it (omega 5x the region)
    inside = m.disagreement(x, torch.zeros(*x.shape[:-1], 1, dtype=x.dtype))
    far = x.clone()
    far[..., 1] = 5 * plant.state_high[1]
    outside = m.disagreement(far, torch.zeros(*x.shape[:-1], 1, dtype=x.dtype))
    assert bool((outside.mean(1) > 5 * inside.mean(1)).all())


def test_each_learner_of_the_fitted_model_is_a_single_run_of_its_own_seed():
    plant = Pendulum()
    both = model(plant, 2, [0, 1])
    single = model(plant, 1, [1])
    for a, b in zip(both.parameters(), single.parameters()):
        assert torch.equal(a[3:], b)              # learner 1's members = the single run's
    buf2, buf1 = transitions(plant, [0, 1], 200), transitions(plant, [1], 200)
    for m, buf, seeds in ((both, buf2, [5, 6]), (single, buf1, [6])):
        gens = [torch.Generator().manual_seed(s) for s in seeds]
        m.fit(buf, torch.optim.Adam(m.parameters(), lr=1e-3), 5, 64, gens)
    for a, b in zip(both.parameters(), single.parameters()):
        assert torch.allclose(a[3:], b, atol=1e-12, rtol=0)
    x = torch.zeros(2, 4, 2, dtype=torch.float64)
    assert torch.allclose(both.predict(x, torch.ones(2, 4, 1, dtype=torch.float64))[1],
                          single.predict(x[1:], torch.ones(1, 4, 1, dtype=torch.float64))[0])


def test_an_unfitted_model_has_no_gain_so_the_first_actions_are_exploration():
    m = model(Pendulum(), 2, [0, 1])
    x = torch.randn(2, 5, 2, dtype=torch.float64)
    assert torch.equal(m.gain_vjp(x, torch.ones_like(x)), torch.zeros(2, 5, 1,
                                                                      dtype=torch.float64))


def test_the_buffer_keeps_only_what_it_is_told_wraps_when_full_and_holds_out_every_tenth():
    buf = ReplayBuffer(2, 25, 1, 1, torch.float64, torch.device("cpu"), holdout=10)
    for k in range(30):
        x = torch.full((2, 1), float(k), dtype=torch.float64)
        keep = torch.tensor([True, k % 2 == 0])     # learner 1: every other step restarts
        buf.add(x, x, x[:, 0], x + 1, keep)
    assert buf.size.tolist() == [25, 15]
    held = buf.data["x"][0, ::10, 0].tolist()        # slots 0, 10, 20 of learner 0
    assert held == [25.0, 10.0, 20.0]                 # slot 0 overwritten by step 25
    gens = [torch.Generator().manual_seed(0), torch.Generator().manual_seed(1)]
    fit = buf.sample(gens, 200)["x"][0, :, 0]
    assert not (set(fit.tolist()) & set(held))       # the fit never sees the held-out ones
    out = buf.sample(gens, 50, fit=False)["x"][1, :, 0]
    assert set(out.tolist()) <= {0.0, 20.0}          # learner 1's slots 0 and 10: steps 0, 20
    pair = buf.sample(gens, 10)
    assert torch.equal(pair["x_next"], pair["x"] + 1)    # one transition's fields together
