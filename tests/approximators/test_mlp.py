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


def test_skip_must_be_a_bool():
    with pytest.raises(TypeError, match="skip must be true or false"):
        MLP(1, low=[-1.0], high=[1.0], skip="yes")


def test_bad_input_shape():
    with pytest.raises(ValueError, match="in_dim=2"):
        make()(torch.zeros(3, 1, 3, dtype=torch.float64))


def make_skip(P=3):
    net = MLP(P, low=[-math.pi, -4.0], high=[math.pi, 4.0], hidden=[8], periodic=[True, False],
              output_init="zero", output_scale=2.0, skip=True).double()
    net.reset_parameters([torch.Generator().manual_seed(i) for i in range(P)])
    return net


def test_skip_starts_at_zero_and_adds_a_linear_map_of_the_encoding():
    net = make_skip()
    x = torch.randn(3, 5, 2, dtype=torch.float64)
    assert net(x).abs().max() == 0
    with torch.no_grad():
        net.skip.copy_(torch.tensor([[1.0], [-2.0], [0.5]], dtype=torch.float64))
    expected = 2.0 * (torch.cos(x[..., 0]) - 2 * torch.sin(x[..., 0]) + 0.5 * x[..., 1] / 4.0)
    assert torch.allclose(net(x)[..., 0], expected, atol=1e-12)


def test_skip_is_a_parameter_with_its_own_gradient():
    net = make_skip(P=1)
    assert any(p is net.skip for p in net.parameters())
    x = torch.tensor([[[0.3, 1.0]]], dtype=torch.float64)
    (g,) = torch.autograd.grad(net(x).sum(), net.skip)
    assert torch.allclose(g[0, :, 0], 2.0 * torch.tensor([math.cos(0.3), math.sin(0.3), 0.25],
                                                           dtype=torch.float64))


def test_skip_learners_match_single_runs():
    net = make_skip()
    with torch.no_grad():
        for p in net.parameters():
            p.add_(torch.randn(p.shape, generator=torch.Generator().manual_seed(7),
                               dtype=torch.float64))
    x = torch.randn(3, 4, 2, dtype=torch.float64)
    y = net(x)
    for i in range(3):
        single = make_skip(P=1)
        with torch.no_grad():
            for mine, theirs in zip(single.parameters(), net.parameters()):
                mine.copy_(theirs[i:i + 1])
        assert torch.allclose(single(x[i:i + 1]), y[i:i + 1], atol=1e-14)


def test_mlp_presets_compose_to_the_documented_recipe(cfg_factory):
    cfg = cfg_factory("approximator=mlp", "model=mlp")
    assert (cfg.learner.eta_v, cfg.learner.normalise) == (0.3, "vario_eta")
    assert cfg.model.network.skip and cfg.model.eta_m == 0.01


@pytest.mark.slow
@pytest.mark.learning
def test_mlp_model_preset_learns_the_pendulum_gain_from_transitions(cfg_factory):
    """conf/model/mlp.yaml fitted on random transitions (eq. 3.35): gain -> (0, 1/(m l^2))."""
    from torch_ctrl.experiments import _ct_build as build
    from torch_ctrl.experiments._plant import build_plant

    cfg = cfg_factory("approximator=mlp", "model=mlp", "population=2")
    system = build_plant(cfg)
    model = build.build_model(cfg, system, 2, build.generators(0, 2), torch.float64,
                              torch.device("cpu"))
    gen = torch.Generator().manual_seed(0)
    low = torch.tensor(system.state_low, dtype=torch.float64)
    high = torch.tensor(system.state_high, dtype=torch.float64)
    mask = torch.ones(2, dtype=torch.bool)
    for _ in range(3000):
        x = low + (high - low) * torch.rand(2, 2, generator=gen, dtype=torch.float64)
        u = system.u_max * (2 * torch.rand(2, 1, generator=gen, dtype=torch.float64) - 1)
        model.update(x, u, system.integrate(x, u), system.dt, mask)
    x = low + (high - low) * torch.rand(2, 50, 2, generator=gen, dtype=torch.float64)
    gain = model.gain(x)[..., 0]                          # (P, 50, 2)
    assert gain[..., 0].abs().max() < 0.1
    assert (gain[..., 1] - 1 / (system.mass * system.length ** 2)).abs().max() < 0.15
