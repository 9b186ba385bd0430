import pytest
import torch

from torch_ctrl.som import kernels
from torch_ctrl.som.lattice import Lattice
from torch_ctrl.som.map import (SelfOrganisingMap, generators, init_pca, sample_order,
                                train_batch, train_online)
from torch_ctrl.som.schedules import Schedule
from torch_ctrl.som.settings import SOMSettings, fit


def clusters(n_per: int = 50, dim: int = 10, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Four separable clusters at the corners of a 16 x 8 rectangle in a random plane."""
    g = torch.Generator().manual_seed(seed)
    basis = torch.linalg.qr(torch.randn(dim, 2, generator=g, dtype=torch.float64))[0].T
    corners = torch.tensor([[-8.0, -4.0], [8.0, -4.0], [-8.0, 4.0], [8.0, 4.0]],
                           dtype=torch.float64)
    centres = corners @ basis
    noise = 0.2 * torch.randn(4, n_per, dim, generator=g, dtype=torch.float64)
    return (centres[:, None, :] + noise).reshape(-1, dim), centres


def test_quantization_error_of_a_map_equal_to_the_data_is_zero():
    data = torch.randn(12, 3, dtype=torch.float64)
    som = SelfOrganisingMap(Lattice(3, 4), data[None].clone())
    assert float(som.quantization_error(data)[0]) == 0.0
    assert torch.equal(som.winners(data)[0], torch.arange(12))


def test_quantization_error_matches_eq_4_7():
    data = torch.tensor([[0.0, 0.0], [3.0, 4.0], [10.0, 0.0]], dtype=torch.float64)
    som = SelfOrganisingMap(Lattice(1, 2), torch.tensor([[[0.0, 0.0], [10.0, 1.0]]],
                                                        dtype=torch.float64))
    # winners: 0, 0 (distance 5 vs sqrt(58)), 1 (distance 1)
    assert float(som.quantization_error(data)[0]) == pytest.approx((0 + 5 + 1) / 3)


@pytest.mark.parametrize("kind", ["hexagonal", "rectangular"])
@pytest.mark.parametrize("kernel", ["gaussian", "bubble"])
def test_batch_map_reaches_a_fixed_point_with_a_unit_on_each_cluster_centre(kind, kernel):
    data, centres = clusters()
    lattice = Lattice(2, 2, kind)
    som = init_pca(lattice, data[None])
    # the kernel narrows until nodes no longer pull on each other (bubble: radius < 1)
    train_batch(som, data, kernels.get(kernel), Schedule("linear", 0.6, 0.1), epochs=10)
    before = som.weights.clone()
    train_batch(som, data, kernels.get(kernel), Schedule("linear", 0.1, 0.1), epochs=1)
    assert torch.allclose(som.weights, before, atol=1e-12)
    gap = torch.cdist(centres, som.weights[0]).min(1).values
    assert float(gap.max()) < 0.2  # noise of a cluster mean: 0.2 sqrt(10 / 50) = 0.09
    assert float(som.topographic_error(data)[0]) <= 0.5


def test_online_rule_step_is_eq_4_3():
    lattice = Lattice(1, 3, "rectangular")
    w0 = torch.tensor([[[0.0], [1.0], [2.0]]], dtype=torch.float64)
    som = SelfOrganisingMap(lattice, w0.clone())
    x = torch.tensor([[1.2]], dtype=torch.float64)
    train_online(som, x, kernels.gaussian, Schedule("linear", 0.5, 0.0),
                 Schedule("linear", 1.0, 0.5), order=torch.zeros(1, 1, dtype=torch.long))
    h = 0.5 * torch.exp(-torch.tensor([1.0, 0.0, 1.0], dtype=torch.float64) / 2)
    assert torch.allclose(som.weights[0, :, 0], w0[0, :, 0] + h * (1.2 - w0[0, :, 0]))


def test_online_map_orders_a_line():
    g = torch.Generator().manual_seed(1)
    data = torch.rand(400, 1, generator=g, dtype=torch.float64)
    lattice = Lattice(1, 8, "rectangular")
    som = SelfOrganisingMap(lattice, 0.5 + 0.01 * torch.randn(1, 8, 1, generator=g,
                                                              dtype=torch.float64))
    train_online(som, data, kernels.gaussian, Schedule("linear", 0.5, 0.01),
                 Schedule("linear", 3.0, 0.5), sample_order(400, 5, generators(0, 1)))
    w = som.weights[0, :, 0]
    steps = w[1:] - w[:-1]
    assert bool((steps > 0).all()) or bool((steps < 0).all())
    assert float(som.topographic_error(data)[0]) < 0.05


@pytest.mark.parametrize("rule", ["online", "batch"])
@pytest.mark.parametrize("init", ["pca", "random"])
def test_population_member_i_equals_a_single_run_with_seed_plus_i(rule, init):
    data, _ = clusters(n_per=20)
    settings = SOMSettings(rule=rule, init=init, epochs=3)
    pop = fit(data, 2, 3, settings, seed=5, population=3)
    for i in range(3):
        single = fit(data, 2, 3, settings, seed=5 + i, population=1)
        assert torch.equal(pop.weights[i], single.weights[0])


def test_population_with_one_data_set_per_learner():
    data, _ = clusters(n_per=20)
    sets = torch.stack([data, data + 1.0])
    pop = fit(sets, 2, 2, SOMSettings(rule="online", init="random", epochs=2), seed=0,
              population=2)
    single = fit(data + 1.0, 2, 2, SOMSettings(rule="online", init="random", epochs=2), seed=1)
    assert torch.equal(pop.weights[1], single.weights[0])
