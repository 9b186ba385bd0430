import math

import pytest
import torch

from torch_ctrl.approximators import MLP


def make(P=3, output_init="uniform"):
    net = MLP(P, low=[-math.pi, -4.0], high=[math.pi, 4.0], hidden=[8, 8],
              periodic=[True, False], output_init=output_init).double()
    net.reset_parameters([torch.Generator().manual_seed(i) for i in range(P)])
    return net


def test_shapes_and_zero_output_init():
    assert make(output_init="zero")(torch.randn(3, 5, 2, dtype=torch.float64)).abs().max() == 0
    assert make()(torch.randn(3, 5, 2, dtype=torch.float64)).shape == (3, 5, 1)


def test_learners_are_independent_and_match_single_runs():
    net = make()
    x = torch.randn(3, 4, 2, dtype=torch.float64)
    y = net(x)
    for i in range(3):
        single = MLP(1, low=[-math.pi, -4.0], high=[math.pi, 4.0], hidden=[8, 8],
                     periodic=[True, False], output_init="uniform").double()
        single.reset_parameters([torch.Generator().manual_seed(i)])
        assert torch.allclose(single(x[i:i + 1]), y[i:i + 1], atol=1e-14)


def test_periodic_encoding_wraps():
    net = make()
    x = torch.randn(3, 4, 2, dtype=torch.float64)
    assert torch.allclose(net(x), net(x + torch.tensor([2 * math.pi, 0.0])), atol=1e-12)


def test_gradcheck_across_wrap():
    net = make(P=1)
    x = torch.tensor([[[math.pi - 1e-3, 0.5], [-math.pi + 1e-3, -0.5]]], dtype=torch.float64,
                     requires_grad=True)
    assert torch.autograd.gradcheck(net, (x,))


def test_bad_input_shape():
    with pytest.raises(ValueError, match="in_dim=2"):
        make()(torch.zeros(3, 1, 3, dtype=torch.float64))
