import math

import pytest
import torch

from torch_ctrl.approximators import NRBF
from torch_ctrl.approximators.scattered_nrbf import ScatteredNRBF
from torch_ctrl.ct.value import ValueLearner

LOW, HIGH = [-math.pi, -4.0], [math.pi, 4.0]


def gens(P, seed=0):
    return [torch.Generator().manual_seed(seed + i) for i in range(P)]


def scattered(P=2, rows=15, cols=15, init_scale=1.0, seed=0, **kw):
    net = ScatteredNRBF(P, LOW, HIGH, rows=rows, cols=cols, periodic=[True, False],
                        init_scale=init_scale, **kw)
    net.reset_parameters(gens(P, seed))
    return net


def uniform_states(P, N, seed=1):
    g = torch.Generator().manual_seed(seed)
    u = torch.rand(P, N, 2, generator=g, dtype=torch.float64)
    return u * torch.tensor([2 * math.pi, 8.0], dtype=torch.float64) + torch.tensor(LOW)


def smooth(x):
    """A smooth periodic test function of (theta, omega)."""
    return (torch.cos(x[..., 0]) + 0.3 * torch.sin(x[..., 1]))[..., None]


def load(net, f):
    """Weights = f at the centres (an NRBF then approximates f)."""
    with torch.no_grad():
        net.weight.copy_(f(net.centres))


def jittered(net, scale=0.3, seed=2):
    g = torch.Generator().manual_seed(seed)
    return net.centres + scale * torch.randn(net.centres.shape, generator=g,
                                             dtype=torch.float64) * net.spacing


@pytest.mark.parametrize("rows,cols,width", [(15, 15, 1.0), (12, 9, [0.7, 1.3])])
def test_equals_grid_nrbf_when_centres_are_on_the_grid(rows, cols, width):
    grid = NRBF(3, LOW, HIGH, counts=[rows, cols], periodic=[True, False], width=width,
                init_scale=1.0)
    grid.reset_parameters(gens(3))
    net = scattered(3, rows, cols, width=width)
    assert torch.equal(net.weight, grid.weight)
    x = uniform_states(3, 200) * 1.5
    assert torch.allclose(net.features(x), grid.features(x), atol=1e-12)
    assert torch.allclose(net(x), grid(x), atol=1e-12)


def test_partition_of_unity_far_from_every_centre():
    net = scattered()
    net.place(jittered(net, scale=2.0))
    x = torch.randn(2, 50, 2, dtype=torch.float64) * 1e3
    phi = net.features(x)
    assert torch.isfinite(phi).all() and (phi >= 0).all()
    assert torch.allclose(phi.sum(-1), torch.ones(2, 50, dtype=torch.float64))


def test_coinciding_centres_keep_a_width():
    net = scattered(P=1, rows=3, cols=3)
    net.place(torch.zeros(1, 9, 2, dtype=torch.float64))
    assert (net.sigmas > 0).all()
    phi = net.features(uniform_states(1, 20))
    assert torch.isfinite(phi).all()
    assert torch.allclose(phi.sum(-1), torch.ones(1, 20, dtype=torch.float64))


@pytest.mark.parametrize("theta", [math.pi - 0.01, -math.pi + 0.01, 3 * math.pi - 0.02])
def test_gradcheck_across_the_periodic_wrap(theta):
    net = scattered(P=1)
    net.place(jittered(net))
    x = torch.tensor([[[theta, 0.7]]], dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda z: net(z), (x,))
    w = net.weight.detach().clone().requires_grad_(True)
    phi = net.features(x.detach())
    assert torch.autograd.gradcheck(lambda v: torch.bmm(phi, v), (w,))


def test_continuous_across_the_wrap_with_centres_near_it():
    net = scattered(P=1)
    centres = net.centres.clone()
    centres[0, :5, 0] = math.pi - 0.05          # centres just below the wrap ...
    net.place(centres)
    a = torch.tensor([[[math.pi - 1e-9, 0.3]]], dtype=torch.float64)
    b = torch.tensor([[[-math.pi + 1e-9, 0.3]]], dtype=torch.float64)
    assert torch.allclose(net(a), net(b), atol=1e-7)
    assert (net.centres[..., 0] < math.pi).all() and (net.centres[..., 0] >= -math.pi).all()


def test_place_preserves_the_function():
    net = scattered(P=2)
    load(net, smooth)
    states = uniform_states(2, 600)
    before = net(states)
    rms = net.place(jittered(net), states)
    after = net(states)
    change = (after - before).pow(2).mean().sqrt()
    assert rms.shape == (2,) and rms.max() < 0.02
    assert change < 0.02 * before.std()
    # the same centres again: the weights barely move
    w = net.weight.detach().clone()
    net.place(net.centres.clone(), states)
    assert torch.allclose(net.weight, w, atol=1e-9)


def test_widths_follow_the_centres():
    net = scattered(P=1, rows=6, cols=6)
    before = net.sigmas.clone()
    lo = torch.tensor(LOW, dtype=torch.float64)
    net.place(lo + 0.5 * (net.centres - lo))    # half the spacing everywhere
    assert torch.allclose(net.sigmas, 0.5 * before, atol=1e-12)
    shared = scattered(P=1, rows=6, cols=6, width_rule="shared")
    c = shared.centres.clone()
    c[0, 0] = c[0, 1] + 0.01                   # one crowded pair: shared widths stay equal
    shared.place(c)
    assert torch.allclose(shared.sigmas[0, :, 0], shared.sigmas[0, 0, 0].expand(36))


def test_place_keeps_the_learners_parameter_objects():
    net = scattered(P=2)
    learner = ValueLearner(net, dt=0.02, tau_v=1.0, kappa=0.1, eta_v=1.0)
    weight = net.weight
    net.place(jittered(net), uniform_states(2, 100))
    assert learner.params[0] is weight and net.weight is weight
    x = uniform_states(2, 2)
    est = learner.evaluate(x[:, 0], x[:, 1])
    assert est.grad_w_prev[0].shape == weight.shape
    assert torch.isfinite(est.grad_x).all() and est.grad_x.abs().sum() > 0


def test_population_contract_of_place():
    batch = scattered(P=3, seed=4)
    target = jittered(batch)
    states = uniform_states(3, 300)
    batch.place(target, states)
    for i in range(3):
        single = scattered(P=1, seed=4 + i)
        single.place(target[i:i + 1], states[i:i + 1])
        assert torch.allclose(batch.weight[i], single.weight[0], atol=1e-12)
        assert torch.equal(batch.sigmas[i], single.sigmas[0])
    assert not torch.allclose(batch.weight[0], batch.weight[1])


def test_bad_input_raises():
    net = scattered()
    with pytest.raises(ValueError, match="expects input of shape"):
        net(torch.zeros(2, 4, 3, dtype=torch.float64))
    with pytest.raises(ValueError, match="centres must have shape"):
        net.place(torch.zeros(2, 10, 2, dtype=torch.float64))
    bad = net.centres.clone()
    bad[0, 3, 1] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        net.place(bad)
    with pytest.raises(ValueError, match="at least 2 centres"):
        ScatteredNRBF(1, LOW, HIGH, rows=1, cols=5)
    with pytest.raises(ValueError, match="low must have 2 entries"):
        ScatteredNRBF(1, [0.0, 0.0, 0.0], [1.0, 1.0, 1.0], rows=3, cols=3)
    with pytest.raises(ValueError, match="width_rule"):
        ScatteredNRBF(1, LOW, HIGH, rows=3, cols=3, width_rule="global")
