"""Learning tests: on fixed seeds the swing-up is learned (thesis chapter 5), each < 1 minute."""

import pytest

from tests.conftest import make_cfg
from torch_ctrl.experiments.ct import build_run, first_success, run_test_trial


def learn(*overrides):
    cfg = make_cfg("learner.test_trial=false", *overrides)
    trainer, _ = build_run(cfg)
    trainer.run()
    return cfg, trainer, first_success(trainer.history["success"])


@pytest.mark.learning
def test_thesis_nrbf_known_model_learns_the_swing_up():
    cfg, trainer, first = learn("population=4", "trials=7", "seed=0")
    assert sum(f is not None for f in first) >= 3, first
    # the greedy policy alone (learning and exploration off) now balances the pendulum
    test = run_test_trial(trainer)
    assert (test.history["t_up"][:, 0] > 10).sum() >= 3


@pytest.mark.slow
@pytest.mark.learning
def test_control_affine_learned_model_learns_the_swing_up():
    _, _, first = learn("model=affine", "population=4", "trials=14", "seed=0",
                        "learner.early_stop=true")
    assert sum(f is not None for f in first) >= 3, first
