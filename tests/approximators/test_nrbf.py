import math

import pytest
import torch

from torch_ctrl.approximators import NRBF
from torch_ctrl.approximators.base import wrap_angle


def pendulum_nrbf(P=2, out_dim=1, init_scale=1.0, seed=0):
    net = NRBF(P, low=[-math.pi, -4.0], high=[math.pi, 4.0], counts=[15, 15], out_dim=out_dim,
               periodic=[True, False], init_scale=init_scale)
    net.reset_parameters([torch.Generator().manual_seed(seed + i) for i in range(P)])
    return net


def test_partition_of_unity_anywhere():
    net = pendulum_nrbf()
    x = torch.randn(2, 50, 2, dtype=torch.float64) * 10   # far outside the grid too
    phi = net.features(x)
    assert phi.shape == (2, 50, 225)
    assert torch.allclose(phi.sum(-1), torch.ones(2, 50, dtype=torch.float64))
    assert (phi >= 0).all()


def test_product_form_equals_direct_formula():
    net = pendulum_nrbf()
    x = torch.rand(2, 40, 2, dtype=torch.float64) * torch.tensor([2 * math.pi, 8.0]) - \
        torch.tensor([math.pi, 4.0])
    assert torch.allclose(net.features(x), net.features_direct(x), atol=1e-12)


def test_three_dimensional_model_grid_matches_direct():
    net = NRBF(1, low=[-1, -2, -5], high=[1, 2, 5], counts=[4, 3, 2], out_dim=2,
               periodic=[True, False, False], init_scale=1.0)
    net.reset_parameters([torch.Generator().manual_seed(3)])
    x = torch.rand(1, 30, 3, dtype=torch.float64) * 4 - 2
    assert torch.allclose(net.features(x), net.features_direct(x), atol=1e-12)
    assert net(x).shape == (1, 30, 2)


def test_factored_forward_equals_the_features_times_the_weights():
    """``forward_factored`` (the compiled forward) contracts the weight grid one dimension at a
    time; it gives ``Phi~ w`` (B.8), out_dim > 1 and three dimensions included."""
    for net, x in ((pendulum_nrbf(), torch.randn(2, 20, 2, dtype=torch.float64) * 3),
                   (NRBF(2, [-1, -2, -5], [1, 2, 5], [4, 3, 2], out_dim=2,
                         periodic=[True, False, False], init_scale=1.0),
                    torch.rand(2, 7, 3, dtype=torch.float64) * 4 - 2)):
        net.reset_parameters([torch.Generator().manual_seed(5 + i) for i in range(2)])
        y = net.forward_factored(x)
        assert y.shape == (2, x.shape[1], net.out_dim)
        torch.testing.assert_close(y, torch.bmm(net.features(x), net.weight), rtol=1e-12,
                                   atol=1e-13)


def test_output_bounded_by_weights():
    net = pendulum_nrbf()
    y = net(torch.randn(2, 100, 2, dtype=torch.float64) * 3)
    w = net.weight
    assert (y[0] <= w[0].max() + 1e-12).all() and (y[0] >= w[0].min() - 1e-12).all()


def test_periodic_dimension_is_continuous_across_the_wrap():
    net = pendulum_nrbf()
    a = torch.tensor([[[math.pi - 1e-9, 0.3]], [[math.pi - 1e-9, 0.3]]], dtype=torch.float64)
    b = a.clone()
    b[..., 0] = -math.pi + 1e-9
    assert torch.allclose(net(a), net(b), atol=1e-7)
    c = a.clone()
    c[..., 0] += 4 * math.pi          # unwrapped angle
    assert torch.allclose(net(a), net(c), atol=1e-9)


@pytest.mark.parametrize("theta", [0.3, math.pi - 0.01, -math.pi + 0.01, 3 * math.pi - 0.02])
def test_gradcheck_value_gradient(theta):
    net = pendulum_nrbf(P=1)
    x = torch.tensor([[[theta, 0.7]]], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda z: net(z), (x,))


def test_gradient_matches_closed_form_b17():
    """dV/dx by autograd equals the closed form B.16 (with the shortest-distance sign, 5.4)."""
    net = pendulum_nrbf(P=1)
    x = torch.tensor([[[3.05, -1.2], [-3.1, 2.0]]], dtype=torch.float64, requires_grad=True)
    (g,) = torch.autograd.grad(net(x).sum(), x)
    phi = net.features_direct(x.detach())[0]
    y = net(x.detach())[0, :, 0]
    w = net.weight[0, :, 0].detach()
    grids = torch.meshgrid(torch.arange(15), torch.arange(15), indexing="ij")
    closed = []
    for j in range(2):
        c = net.centres(j)[grids[j].flatten()]
        d = x.detach()[0, :, j, None] - c
        if j == 0:
            d = wrap_angle(d)
        dphi = -d / net.sigmas[j] ** 2 * phi          # normalised by sum Phi_k already
        closed.append(((w - y[:, None]) * dphi).sum(-1))
    assert torch.allclose(g[0], torch.stack(closed, -1), atol=1e-10)


def test_bad_shapes_and_ranges_raise():
    net = pendulum_nrbf()
    with pytest.raises(ValueError, match="expects input of shape"):
        net(torch.zeros(3, 1, 2, dtype=torch.float64))
    with pytest.raises(ValueError, match="dimension 0"):
        NRBF(1, low=[1.0], high=[0.0], counts=[5])
    with pytest.raises(ValueError, match="width"):
        NRBF(1, low=[0.0], high=[1.0], counts=[5], width=[1.0, 2.0])
