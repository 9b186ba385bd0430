"""Exploration that decays over a time-based run (``policy.exploration.schedule=time_decay``,
issue 12; thesis 7.3 found less exploration later helps)."""

from __future__ import annotations

import pytest
import torch

from tests.conftest import make_cfg
from torch_ctrl import experiments
from torch_ctrl.ct.exploration import FilteredNoise
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments.docking import build_run

FAST = ("env.controller_dt=1.0", "learner.integrator=exact",
        "policy.exploration.discretisation=unit", "logger=none", "population=2")


def noise(schedule: str, decay_time: float | None = None) -> FilteredNoise:
    gens = [torch.Generator().manual_seed(i) for i in range(2)]
    return FilteredNoise(2, 1, 0.5, 1.0, 0.8, -1.0, 1.0, 10, gens, torch.float64,
                         schedule=schedule, decay_time=decay_time)


def test_time_decay_scales_sigma_linearly_to_zero_over_decay_time():
    n, plain = noise("time_decay", decay_time=4.0), noise("value")
    value = torch.tensor([-2.0, 0.0], dtype=torch.float64)             # full and half sigma
    trial = torch.zeros(2, dtype=torch.long)
    for k in range(1, 12):                  # as the trainer: advance, then sigma; 0.5 s a step
        n.advance(), plain.advance()
        want = plain.sigma(value, trial) * max(0.0, 1 - 0.5 * k / 4.0)
        assert torch.allclose(n.sigma(value, trial), want, rtol=0, atol=1e-15)
    assert n.sigma(value, trial).abs().max() == 0 and plain.sigma(value, trial).min() > 0
    state = n.state_dict()
    fresh = noise("time_decay", decay_time=4.0)
    fresh.load_state_dict(state)                                        # the clock is saved
    assert int(fresh.steps) == 11


def test_time_decay_needs_a_decay_time():
    with pytest.raises(ValueError, match="decay_time"):
        noise("time_decay")


def test_docking_time_decay_defaults_to_the_run_duration():
    cfg = make_cfg("experiment=docking_ctrl", "policy.exploration.schedule=time_decay",
                   "env.duration=800", *FAST)
    experiments.validate(cfg)
    trainer = build_run(cfg)[0]
    assert trainer.noise.schedule == "time_decay" and trainer.noise.decay_time == 800.0
    cfg = make_cfg("experiment=docking_ctrl", "policy.exploration.schedule=time_decay",
                   "policy.exploration.decay_time=300", *FAST)
    assert build_run(cfg)[0].noise.decay_time == 300.0


@pytest.mark.parametrize("overrides, key", [
    (("policy.exploration.schedule=linear_decay",), "policy.exploration.schedule"),
    (("policy.exploration.schedule=time_decay", "policy.exploration.decay_time=-5"),
     "policy.exploration.decay_time"),
    (("policy.exploration.decay_time=100",), "policy.exploration.decay_time"),   # not read
])
def test_bad_decay_values_name_their_key(overrides, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        experiments.validate(make_cfg("experiment=docking_ctrl", *overrides, *FAST))


def test_pendulum_time_decay_needs_a_decay_time():
    with pytest.raises(ConfigError, match=r"policy\.exploration\.decay_time"):
        experiments.validate(make_cfg("policy.exploration.schedule=time_decay"))
    experiments.validate(make_cfg("policy.exploration.schedule=time_decay",
                                  "policy.exploration.decay_time=200"))


def test_the_euler_noise_filter_is_refused_where_it_is_unstable():
    """``n <- (1 - dt/tau_n) n + (dt/tau_n) N`` at ``dt = 2 tau_n`` flips sign every step and its
    variance grows without bound: refused, pointing to the unit filter."""
    n = FilteredNoise(1, 1, 1.0, 0.5, 1.0, -1.0, 1.0, 2000, [torch.Generator().manual_seed(0)],
                      torch.float64)
    draws = torch.stack([n.advance()[0, 0].clone() for _ in range(2000)])
    assert draws[1000:].abs().mean() > 3 * draws[:50].abs().mean()   # grows: variance 4 k at step k
    with pytest.raises(ConfigError, match=r"policy\.exploration\.discretisation"):
        experiments.validate(make_cfg("env.dt=1.0"))                    # the pendulum too
    experiments.validate(make_cfg("env.dt=1.0", "policy.exploration.discretisation=unit"))
