import pytest
import torch

from torch_ctrl.som.projection import (fit_projection, plane_grid, state_action_vectors,
                                       value_on_plane)
from torch_ctrl.som.settings import SOMSettings, fit


def planar_data(n: int = 200, dim: int = 6) -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    basis = torch.linalg.qr(torch.randn(dim, 2, generator=g, dtype=torch.float64))[0].T
    coeff = torch.randn(n, 2, generator=g, dtype=torch.float64) * torch.tensor([3.0, 1.0])
    return coeff @ basis + torch.randn(dim, generator=g, dtype=torch.float64)


def test_projection_of_data_in_a_2d_plane_keeps_all_variance():
    data = planar_data()
    proj = fit_projection(data)
    assert proj.variance_kept == pytest.approx(1.0, abs=1e-12)
    # lifting the projected points gives the points back (they lie in the plane)
    assert torch.allclose(proj.lift(proj.project(data)), data, atol=1e-10)


def test_projection_of_a_map_trained_on_planar_data_keeps_all_variance():
    data = planar_data()
    som = fit(data, 4, 4, SOMSettings(rule="batch", epochs=5))
    proj = fit_projection(som.weights[0])
    assert proj.variance_kept == pytest.approx(1.0, abs=1e-10)


def test_variance_kept_is_eq_4_12():
    g = torch.Generator().manual_seed(2)
    m = torch.randn(30, 5, generator=g, dtype=torch.float64) * torch.tensor([5.0, 3, 1, 1, 1])
    proj = fit_projection(m)
    s = torch.linalg.svdvals(m - m.mean(0))
    assert proj.variance_kept == pytest.approx(float((s[:2] ** 2).sum() / (s ** 2).sum()))
    assert proj.variance_kept < 1.0


def test_value_on_plane_evaluates_the_value_at_the_lifted_state():
    states = planar_data(dim=3)
    values = states[:, 0] ** 2
    proj = fit_projection(state_action_vectors(states, values=values))
    gx, gy = plane_grid(proj.project(state_action_vectors(states, values=values)), resolution=5)
    v = value_on_plane(proj, lambda x: x[:, 0] ** 2, gx, gy, state_dim=3)
    lifted = proj.lift(torch.stack((gx.reshape(-1), gy.reshape(-1)), 1))
    assert v.shape == (5, 5)
    assert torch.allclose(v.reshape(-1), lifted[:, 0] ** 2)


def test_state_action_vectors_follow_eq_4_13():
    x, u, q = torch.randn(7, 2), torch.randn(7, 1), torch.randn(7)
    p = state_action_vectors(x, u, q)
    assert p.shape == (7, 4)
    assert torch.equal(p[:, :2], x) and torch.equal(p[:, 2], u[:, 0]) and torch.equal(p[:, 3], q)
    assert state_action_vectors(x, u).shape == (7, 3)


def test_projecting_points_of_the_wrong_dimension_is_an_error():
    proj = fit_projection(planar_data(dim=4))
    with pytest.raises(ValueError, match="dimension 3 but the projection was fitted in "
                                         "dimension 4"):
        proj.project(torch.zeros(2, 3))
