"""Learned dynamics models (eq. 3.35-3.36): fitting, gain by autograd, agreement with f."""

import math
from dataclasses import replace

import pytest
import torch

from tests.conftest import make_cfg
from train import train

from torch_ctrl.experiments import _ct_build as build
from torch_ctrl.experiments.ct import build_run
from torch_ctrl.systems.pendulum import Pendulum

PEND = Pendulum()


def fit_on_samples(kind_overrides, n=3000, seed=0, dt=0.02):
    """Fit a model for one learner on random transitions of the true pendulum."""
    cfg = make_cfg(*kind_overrides, "dtype=float64")
    gens = build.generators(seed, 1)
    model = build.build_model(cfg, PEND, 1, gens, torch.float64, torch.device("cpu"))
    g = torch.Generator().manual_seed(seed + 100)
    for _ in range(n):
        x = (torch.rand(1, 2, generator=g, dtype=torch.float64) * 2 - 1) * \
            torch.tensor([math.pi, 3.0], dtype=torch.float64)
        u = (torch.rand(1, 1, generator=g, dtype=torch.float64) * 2 - 1) * 5.0
        model.update(x, u, replace(PEND, dt=dt).integrate(x, u), dt, torch.tensor([True]))
    return model


@pytest.mark.slow
def test_affine_and_full_models_agree_with_true_dynamics_after_fitting():
    g = torch.Generator().manual_seed(7)
    x = (torch.rand(1, 200, 2, generator=g, dtype=torch.float64) * 2 - 1) * \
        torch.tensor([math.pi * 0.9, 2.5], dtype=torch.float64)
    u = (torch.rand(1, 200, 1, generator=g, dtype=torch.float64) * 2 - 1) * 4.0
    truth = PEND.f(x, u)
    scale = truth[..., 1].abs().mean()
    for overrides in (["model=affine"], ["model=nrbf"]):
        model = fit_on_samples(overrides)
        err = (model.predict(x, u) - truth)[..., 1].abs().mean()
        assert err < 0.15 * scale, (overrides, float(err), float(scale))
        # and far better than the untrained model
        fresh = build.build_model(make_cfg(*overrides, "dtype=float64"), PEND, 1,
                                  build.generators(0, 1), torch.float64, torch.device("cpu"))
        assert (fresh.predict(x, u) - truth)[..., 1].abs().mean() > 3 * err


@pytest.mark.slow
def test_learned_gain_converges_to_true_gain_on_visited_states():
    """A short swing-up run with the control-affine model: d omega_dot/du -> 1/(m l^2) = 1 and
    d theta_dot/du -> 0 on the states the learner visited."""
    cfg = make_cfg("model=affine", "population=1", "trials=3", "dtype=float64",
                   "learner.test_trial=false")
    trainer, _ = build_run(cfg, record_trajectory=True)
    before = trainer.model.gain(trainer.env.x[:, None])[0, 0]
    trainer.run()
    visited = torch.stack([x[0] for x, _ in trainer.trajectory[-1000:]])[None]
    gain = trainer.model.gain(visited)[0]                       # (N, 2, 1)
    assert before.abs().max() == 0                              # starts knowing nothing
    assert (gain[:, 1, 0] - 1).abs().median() < 0.25
    assert gain[:, 0, 0].abs().median() < 0.1


@pytest.mark.slow
def test_too_large_model_rate_is_caught_as_divergence(tmp_path):
    summary = train(make_cfg("model=affine", "model.rule=lms", "model.eta_m=1e5",
                             "population=1", "trials=2", "logger.progress_every=0"), tmp_path)
    assert summary["status"] == "diverged" and summary["diverged"][0]["what"] == "model error"
    assert (tmp_path / "checkpoint.pt").is_file()


def test_nlms_removes_the_chosen_fraction_of_the_error():
    """With an NRBF model NLMS is exact: one update removes nlms_step of the sample's error."""
    cfg = make_cfg("model=nrbf", "model.rule=nlms", "model.nlms_step=0.5", "dtype=float64")
    model = build.build_model(cfg, PEND, 1, build.generators(0, 1), torch.float64,
                              torch.device("cpu"))
    x = torch.tensor([[0.4, -1.0]], dtype=torch.float64)
    u = torch.tensor([[2.0]], dtype=torch.float64)
    x_next = PEND.integrate(x, u)              # dt = 0.02
    target = (x_next - x) / 0.02
    before = target - model.predict(x, u)
    model.update(x, u, x_next, 0.02, torch.tensor([True]))
    after = target - model.predict(x, u)
    assert torch.allclose(after, 0.5 * before, atol=1e-9)
