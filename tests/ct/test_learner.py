import math

import torch

from torch_ctrl.approximators import NRBF
from torch_ctrl.ct.exploration import FilteredNoise
from torch_ctrl.ct.model import KnownModel
from torch_ctrl.ct.policy import ValueGradientPolicy, sigmoid
from torch_ctrl.ct.value import ValueLearner
from torch_ctrl.systems.pendulum import Pendulum


def nrbf(P=1, init_scale=0.5):
    net = NRBF(P, low=[-math.pi, -4.0], high=[math.pi, 4.0], counts=[5, 5],
               periodic=[True, False], init_scale=init_scale)
    net.reset_parameters([torch.Generator().manual_seed(i) for i in range(P)])
    return net


def test_td_error_is_eq_3_27():
    net = nrbf()
    lr = ValueLearner(net, dt=0.02, tau_v=1.0, kappa=0.1, eta_v=1.0)
    xp, x = torch.tensor([[0.1, 0.2]], dtype=torch.float64), torch.tensor([[0.3, -0.1]],
                                                                          dtype=torch.float64)
    est = lr.evaluate(xp, x)
    r = torch.tensor([0.7], dtype=torch.float64)
    vp, v = net(xp[:, None])[0, 0, 0], net(x[:, None])[0, 0, 0]
    expected = 0.7 + ((1 - 0.02 / 1.0) * v - vp) / 0.02
    assert torch.allclose(lr.td_error(r, est), expected.reshape(1))


def test_trace_and_weight_update_eq_3_29_to_3_31():
    net = nrbf()
    lr = ValueLearner(net, dt=0.02, tau_v=1.0, kappa=0.1, eta_v=3.0)
    lr.traces[0].fill_(0.5)
    w0 = net.weight.detach().clone()
    xp, x = torch.tensor([[0.1, 0.2]], dtype=torch.float64), torch.tensor([[0.3, -0.1]],
                                                                          dtype=torch.float64)
    est = lr.evaluate(xp, x)
    phi = net.features(xp[:, None])[0, 0]          # dV/dw of an NRBF (B.13)
    assert torch.allclose(est.grad_w_prev[0][0, :, 0], phi)
    delta = torch.tensor([0.4], dtype=torch.float64)
    lr.update(delta, est, torch.tensor([True]))
    e = 0.5 + 0.02 * (-0.5 / 0.1 + phi)
    assert torch.allclose(lr.traces[0][0, :, 0], e)
    assert torch.allclose(net.weight[0, :, 0], w0[0, :, 0] + 0.02 * 3.0 * 0.4 * e)


def test_known_model_gain_is_autograd_of_f():
    pend = Pendulum(mass=2.0, length=0.5)
    x = torch.randn(4, 2, dtype=torch.float64)
    a = torch.randn(4, 2, dtype=torch.float64)
    g = KnownModel(pend).gain_vjp(x, a)
    assert torch.allclose(g[:, 0], a[:, 1] / (2.0 * 0.25))


def test_policy_is_eq_3_20_and_bounded():
    pend = Pendulum()
    pol = ValueGradientPolicy(KnownModel(pend), u_max=5.0, c=0.1)
    grad = torch.tensor([[0.0, 0.02], [0.0, 100.0]], dtype=torch.float64)
    u = pol.act(torch.zeros(2, 2, dtype=torch.float64), grad)
    assert torch.allclose(u[0, 0], 5.0 * sigmoid(torch.tensor(0.2, dtype=torch.float64)))
    assert u[1, 0] < 5.0 and u[1, 0] > 4.9
    assert torch.allclose(sigmoid(torch.tensor(1e9)), torch.tensor(1.0))


def test_exploration_noise_level_and_sigma_schedule():
    gens = [torch.Generator().manual_seed(0)]
    noise = FilteredNoise(1, 1, dt=0.02, tau_n=0.5, sigma_0=0.5, v0=-1, v1=1,
                          steps_per_trial=20000, generators=gens, dtype=torch.float64)
    ns = torch.stack([noise.advance()[0, 0] for _ in range(20000)])
    expected = math.sqrt(0.02 / (2 * 0.5 - 0.02))
    assert abs(ns[2000:].std().item() - expected) < 0.15 * expected
    v = torch.tensor([-2.0, 0.0, 2.0], dtype=torch.float64)
    noise3 = FilteredNoise(3, 1, 0.02, 0.5, 0.5, -1, 1, 10, [torch.Generator()] * 3,
                           torch.float64, schedule="linear_decay", trials=4)
    s = noise3.sigma(v, torch.tensor([0, 2, 3]))      # trials 1, 3 and 4 (the last) of 4
    assert torch.allclose(s, torch.tensor([0.5, 0.25 / 3, 0.0], dtype=torch.float64))
