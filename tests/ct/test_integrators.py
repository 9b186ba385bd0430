"""Hand-computed single steps of the value learner and the exploration filter (issue 10): the
exact integrator against the analytic solution of the trace ODE, vario-eta's normalised step,
the ``unit`` noise discretisation's variance, and masks that keep a NaN learner out."""

import math

import torch

from torch_ctrl.approximators import NRBF
from torch_ctrl.ct.exploration import FilteredNoise
from torch_ctrl.ct.learned_model import FullModel
from torch_ctrl.ct.value import ValueLearner

F64 = torch.float64


def nrbf(P=1, init_scale=0.5, counts=(5, 5)):
    net = NRBF(P, low=[-math.pi, -4.0], high=[math.pi, 4.0], counts=list(counts),
               periodic=[True, False], init_scale=init_scale)
    net.reset_parameters([torch.Generator().manual_seed(i) for i in range(P)])
    return net


def one_step(integrator, dt=0.05, kappa=0.1, tau_v=1.0, eta=2.0, e0_seed=3, **kw):
    net = nrbf()
    lr = ValueLearner(net, dt=dt, tau_v=tau_v, kappa=kappa, eta_v=eta, integrator=integrator,
                      **kw)
    e0 = torch.randn(lr.traces[0].shape, generator=torch.Generator().manual_seed(e0_seed),
                     dtype=F64)
    lr.traces[0].copy_(e0)
    w0 = net.weight.detach().clone()
    xp = torch.tensor([[0.4, -1.0]], dtype=F64)
    x = torch.tensor([[0.5, -0.8]], dtype=F64)
    est = lr.evaluate(xp, x)
    return net, lr, est, e0, w0, xp, x


def test_exact_integrator_step_is_the_analytic_solution_of_the_trace_and_weight_odes():
    """de/ds = -e/kappa + g, dw/ds = eta delta e(s) over one step with g, delta constant:
    e(dt) in closed form and the weight change as a fine quadrature of e(s) (independent of the
    integrator's formula); and the TD error with the exact discount of a constant reward."""
    dt, kappa, tau_v, eta = 0.05, 0.1, 1.0, 2.0
    net, lr, est, e0, w0, xp, x = one_step("exact", dt, kappa, tau_v, eta)
    g = est.grad_w_prev[0]
    delta = torch.tensor([0.7], dtype=F64)
    lr.update(delta, est, torch.tensor([True]))
    a = math.exp(-dt / kappa)
    assert torch.allclose(lr.traces[0], a * e0 + kappa * (1 - a) * g, atol=1e-14)
    s = torch.linspace(0, dt, 20001, dtype=F64).view(-1, 1, 1, 1)
    e_s = e0 * torch.exp(-s / kappa) + kappa * (1 - torch.exp(-s / kappa)) * g
    integral = torch.trapezoid(e_s, s.flatten(), dim=0)
    assert torch.allclose(net.weight.detach() - w0, eta * 0.7 * integral, atol=1e-10)
    # Euler (first order) misses the same step by far more than the tolerance above
    net_e, lr_e, est_e, *_ = one_step("euler", dt, kappa, tau_v, eta)
    lr_e.update(delta, est_e, torch.tensor([True]))
    assert (net_e.weight.detach() - w0 - eta * 0.7 * integral).abs().max() > 1e-4
    # TD error: r integrated against exp(-s/tau_v) over the step, V discounted by exp(-dt/tau_v)
    r = torch.tensor([0.3], dtype=F64)
    expected = (0.3 * tau_v * (1 - math.exp(-dt / tau_v))
                + math.exp(-dt / tau_v) * est.value - est.value_prev) / dt
    assert torch.allclose(lr.td_error(r, est), expected, atol=1e-14)


def test_vario_eta_step_on_a_hand_computed_case():
    """Two steps, zero traces: each parameter's step is divided by the bias-corrected running
    RMS of its gradient, v_k = b v_{k-1} + (1 - b) g_k^2, RMS = sqrt(v_k / (1 - b^k))."""
    b, dt, eta, kappa = 0.9, 0.02, 3.0, 0.1
    net = nrbf(init_scale=0.0)
    lr = ValueLearner(net, dt=dt, tau_v=1.0, kappa=kappa, eta_v=eta, normalise="vario_eta",
                      vario_decay=b, vario_eps=0.0)
    points = [(torch.tensor([[0.1, 0.2]], dtype=F64), 0.5),
              (torch.tensor([[0.3, -0.4]], dtype=F64), -0.25)]
    w = net.weight.detach().clone().flatten().tolist()
    e = [0.0] * len(w)
    v = [0.0] * len(w)
    for k, (xp, delta) in enumerate(points, start=1):
        est = lr.evaluate(xp, xp)
        g = est.grad_w_prev[0].flatten().tolist()
        lr.update(torch.tensor([delta], dtype=F64), est, torch.tensor([True]))
        for i in range(len(w)):            # by hand, one parameter at a time
            e[i] = (1 - dt / kappa) * e[i] + dt * g[i]
            v[i] = b * v[i] + (1 - b) * g[i] ** 2
            rms = math.sqrt(v[i] / (1 - b ** k))
            w[i] += eta * delta * dt * e[i] / rms
    assert torch.allclose(net.weight.detach().flatten(), torch.tensor(w, dtype=F64),
                          rtol=1e-12, atol=1e-15)
    assert lr.vario_steps.tolist() == [2.0]


def test_unit_discretisation_has_unit_variance_and_the_filter_correlation():
    """n_k = a n_{k-1} + sqrt(1 - a^2) N_k from n_0 = 0: the first step is sqrt(1 - a^2) N_1
    exactly, Var n_k = 1 - a^(2k), and the stationary correlation over m steps is a^m."""
    dt, tau = 0.02, 0.5
    a = math.exp(-dt / tau)
    P, steps = 4000, 200
    gens = [torch.Generator().manual_seed(i) for i in range(P)]
    noise = FilteredNoise(P, 1, dt, tau, 0.5, -1, 1, steps, gens, F64, discretisation="unit")
    first = noise.draws[:, 0].clone()
    ns = torch.stack([noise.advance()[:, 0].clone() for _ in range(steps)])    # (steps, P)
    assert torch.allclose(ns[0], math.sqrt(1 - a * a) * first[:, 0], atol=1e-15)
    for k in (1, 10, 50, 200):
        assert abs(ns[k - 1].var().item() - (1 - a ** (2 * k))) < 4 * math.sqrt(2 / P)
    lag = 25                              # a^25 = exp(-1): one filter time constant
    corr = (ns[150] * ns[150 + lag]).mean() / (ns[150].std() * ns[150 + lag].std())
    assert abs(corr.item() - a ** lag) < 4 / math.sqrt(P)


def test_masked_out_learner_with_nan_keeps_its_state_and_spares_the_others():
    """Learner 1 is outside the mask and its step is NaN: its weights and traces stay exactly,
    learner 0 updates as it would alone (masks select, they do not multiply)."""
    net = nrbf(P=2)
    lr = ValueLearner(net, dt=0.02, tau_v=1.0, kappa=0.1, eta_v=2.0, normalise="vario_eta")
    alone = nrbf(P=1)
    lr1 = ValueLearner(alone, dt=0.02, tau_v=1.0, kappa=0.1, eta_v=2.0, normalise="vario_eta")
    xp = torch.tensor([[0.1, 0.2], [math.nan, 0.0]], dtype=F64)
    w1, e1 = net.weight[1].detach().clone(), lr.traces[0][1].clone()
    est = lr.evaluate(xp, xp)
    assert torch.isnan(est.value[1])
    lr.update(torch.tensor([0.5, math.nan], dtype=F64), est, torch.tensor([True, False]))
    assert torch.equal(net.weight[1].detach(), w1) and torch.equal(lr.traces[0][1], e1)
    assert torch.equal(lr.grad_sq[0][1], torch.zeros_like(lr.grad_sq[0][1]))
    est1 = lr1.evaluate(xp[:1], xp[:1])
    lr1.update(torch.tensor([0.5], dtype=F64), est1, torch.tensor([True]))
    assert torch.equal(net.weight[0].detach(), alone.weight[0].detach())


def test_learned_model_mask_keeps_a_nan_learner_out():
    net = NRBF(2, low=[-math.pi, -4.0, -5.0], high=[math.pi, 4.0, 5.0], counts=[3, 3, 2],
               periodic=[True, False, False], out_dim=2, init_scale=1.0)
    net.reset_parameters([torch.Generator().manual_seed(i) for i in range(2)])
    model = FullModel(net.double(), 2, 1, eta_m=10.0)
    w = [p.detach().clone() for p in model.params]
    x_prev = torch.tensor([[0.1, 0.2], [0.3, math.nan]], dtype=F64)
    u = torch.zeros(2, 1, dtype=F64)
    model.update(x_prev, u, x_prev + 0.01, 0.02, torch.tensor([True, False]))
    for p, old in zip(model.params, w):
        assert torch.equal(p.detach()[1], old[1]) and not torch.equal(p.detach()[0], old[0])


def test_load_state_dict_copies():
    lr = ValueLearner(nrbf(), dt=0.02, tau_v=1.0, kappa=0.1, eta_v=2.0)
    state = {"traces": [torch.ones_like(lr.traces[0])], "grad_sq": [],
             "vario_steps": torch.zeros(1, dtype=F64)}
    lr.load_state_dict(state)
    lr.reset_traces(torch.tensor([True]))
    assert torch.equal(state["traces"][0], torch.ones_like(lr.traces[0]))
