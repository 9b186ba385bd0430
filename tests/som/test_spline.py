"""The spline correction of thesis section 4.4 and the PCA of the data points instead of the map's
weights: the spline, and the views built with them."""

import pytest
import torch

from torch_ctrl.som.projection import fit_projection, state_action_vectors
from torch_ctrl.som.settings import SOMSettings, fit
from torch_ctrl.som.sources import synthetic_swing_up
from torch_ctrl.som.spline import fit_spline
from torch_ctrl.som.views import SPLINE_REACH, project_map


def scattered(n: int = 150) -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    return torch.rand(n, 2, generator=g, dtype=torch.float64) * torch.tensor([4.0, 0.2])


def test_spline_reproduces_an_affine_function_exactly_whatever_the_smoothing():
    x = scattered()
    affine = lambda p: 1.5 - 2.0 * p[:, 0] + 30.0 * p[:, 1]  # noqa: E731
    spline = fit_spline(x, affine(x), smoothing=0.5)
    query = scattered(40) + 0.1
    assert torch.allclose(spline(query), affine(query), atol=1e-9)


def test_spline_interpolates_a_smooth_function_between_its_points():
    x = scattered(300)
    f = lambda p: torch.sin(p[:, 0]) * torch.cos(10 * p[:, 1])  # noqa: E731
    spline = fit_spline(x, f(x), smoothing=1e-8)
    assert (spline(x) - f(x)).abs().max() < 1e-5              # through its points
    inner = torch.stack((torch.linspace(0.5, 3.5, 25), torch.linspace(0.03, 0.17, 25)), 1)
    assert (spline(inner.double()) - f(inner.double())).abs().max() < 0.02   # and between them


def test_spline_survives_repeated_points_and_refuses_no_smoothing():
    x = torch.cat((scattered(), torch.zeros(20, 2, dtype=torch.float64)))
    v = x[:, 0] ** 2
    assert torch.isfinite(fit_spline(x, v, smoothing=1e-3)(x)).all()
    with pytest.raises(ValueError, match="smoothing must be > 0"):
        fit_spline(x, v, smoothing=0.0)


def swing_up_view(**options):
    visited = synthetic_swing_up(400)
    vectors = state_action_vectors(visited.states, visited.actions)
    som = fit(vectors, 3, 4, SOMSettings(rule="batch", epochs=5))
    return visited, vectors, som, project_map(som, vectors, value=visited.value, state_dim=2,
                                              resolution=20, **options)


def test_basis_data_is_the_pca_of_the_samples_and_weights_that_of_the_map():
    _, vectors, som, view = swing_up_view(basis="data")
    assert torch.allclose(view.projection.components, fit_projection(vectors).components)
    _, _, _, thesis = swing_up_view()
    assert torch.allclose(thesis.projection.components, fit_projection(som.weights[0]).components)


def test_lift_shift_is_the_gap_between_v_at_the_lifted_sample_and_v_at_the_sample():
    visited, vectors, _, view = swing_up_view()
    lifted = view.projection.lift(view.data)[:, :2]
    want = (visited.value(lifted) - visited.value(visited.states)).square().mean().sqrt()
    assert view.background_shift == pytest.approx(float(want))
    assert view.background_shift > 0.05        # a state-action space: 4% of the variance lost


def test_spline_background_follows_the_samples_values_and_is_blank_far_from_them():
    visited, _, _, view = swing_up_view(background="spline")
    _, _, _, lift = swing_up_view()
    assert view.background_shift < 0.1 * lift.background_shift
    gx, gy, v = view.background
    plane = torch.stack((gx.reshape(-1), gy.reshape(-1)), 1).double()
    far = torch.cdist(plane, view.data).min(1).values > SPLINE_REACH * float(
        (plane.max(0).values - plane.min(0).values).norm())
    assert far.any() and not far.all()
    assert torch.equal(v.reshape(-1).isnan(), far)


def test_unknown_basis_or_background_is_an_error():
    with pytest.raises(ValueError, match="basis must be one of"):
        swing_up_view(basis="svd")
    with pytest.raises(ValueError, match="background must be one of"):
        swing_up_view(background="cubic")
