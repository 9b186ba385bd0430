"""Population contract (docs/architecture.md#population-contract): learner i of a seed-s
population equals a single run with seed s + i."""

import pytest
import torch

from tests.conftest import make_cfg
from torch_ctrl.experiments.ct import build_run

SHORT = ["env.trial_time=1.5", "env.start=random", "trials=3", "dtype=float64",
         "env.over_rotation=3.0", "env.penalty_time=0.2"]


def run(population, seed, *extra):
    cfg = make_cfg(f"population={population}", f"seed={seed}", *SHORT, *extra)
    trainer, _ = build_run(cfg)
    trainer.run()
    return trainer


def check_contract(*extra):
    batch = run(3, 5, *extra)
    for i in range(3):
        single = run(1, 5 + i, *extra)
        for name in ("t_up", "duration", "return", "td_rms"):
            assert torch.allclose(batch.history[name][i], single.history[name][0], atol=1e-10,
                                  equal_nan=True), name
        for pb, ps in zip(batch.learner.value.parameters(), single.learner.value.parameters()):
            assert torch.allclose(pb[i], ps[0], atol=1e-10)
    # learners really differ from each other (the test could fail)
    assert not torch.allclose(batch.history["return"][0], batch.history["return"][1])


def test_population_contract_nrbf():
    check_contract()


@pytest.mark.slow
def test_population_contract_mlp():
    check_contract("approximator=mlp", "approximator.hidden=[8]", "learner.eta_v=1.0")


def test_per_learner_learning_rates():
    """eta_v may be a (P,) tensor: learner 1 with eta_v = 0 keeps its zero weights."""
    t = run(2, 0, "learner.eta_v=[50.0,0.0]")
    w = t.learner.value.weight
    assert w[0].abs().max() > 0 and w[1].abs().max() == 0
