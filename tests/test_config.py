"""Compose-time validation: a bad value fails before anything runs, naming the key."""

import pytest

from tests.conftest import make_cfg
from torch_ctrl import experiments
from torch_ctrl.errors import ConfigError


def test_default_config_is_the_thesis_pendulum():
    cfg = make_cfg()
    experiments.validate(cfg)
    assert cfg.task == "ct" and cfg.env._target_.endswith("pendulum.Pendulum")
    assert cfg.approximator.counts == [15, 15]
    assert (cfg.learner.tau_v, cfg.learner.kappa, cfg.policy.c, cfg.learner.eta_v) == \
        (1.0, 0.1, 0.1, 50.0)
    assert (cfg.env.dt, cfg.policy.exploration.tau_n, cfg.policy.exploration.sigma_0) == \
        (0.02, 0.5, 0.5)


@pytest.mark.parametrize("override, key", [
    ("learner.kappa=2.0", "learner.kappa"),
    ("learner.kappa=0", "learner.kappa"),
    ("env.dt=0", "env.dt"),
    ("env.dt=-0.02", "env.dt"),
    ("approximator.width=-1.0", "approximator.width"),
    ("approximator.counts=[15,0]", "approximator.counts"),
    ("approximator.counts=[15]", "approximator.counts"),
    ("population=0", "population"),
    ("trials=-3", "trials"),
    ("dtype=float16", "dtype"),
    ("env.start=sideways", "env.start"),
    ("policy.exploration.v1=-5", "policy.exploration.v1"),
    ("learner.integrator=rk45", "learner.integrator"),
    ("learner.eta_v=[1.0,2.0]", "learner.eta_v"),
    ("env.substeps=0", "env.substeps"),
    ("task=nonsense", "task"),
    ("device=cuda:99", "device"),
    ("learner.early_stop=maybe", "learner.early_stop"),
    ("logger.tensorboard=1", "logger.tensorboard"),
])
def test_bad_values_name_their_key(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        experiments.validate(make_cfg(override))


def test_every_approximator_option_composes_and_validates():
    for name in ("nrbf", "mlp"):
        experiments.validate(make_cfg(f"approximator={name}"))


def test_mlp_boolean_key_is_checked_at_compose_time():
    with pytest.raises(ConfigError, match=r"approximator\.skip='yes' is invalid"):
        experiments.validate(make_cfg("approximator=mlp", "approximator.skip=yes"))


def test_nearest_keys_answer_a_typo_with_the_closest_keys_only():
    from torch_ctrl.config import nearest_keys
    keys = ["learner.eta_v", "learner.tau_v", "learner.kappa", "learner", "population"]
    assert nearest_keys("learner.eta_vv", keys) == ["learner.eta_v"]        # not tau_v too
    assert nearest_keys("learnr.eta_v", keys) == ["learner.eta_v"]
    assert nearest_keys("populaton", keys) == ["population"]
    assert nearest_keys("learner.zzz", keys) == []                          # not its parent


def test_a_mandatory_key_left_unset_is_named_in_one_line():
    from omegaconf import OmegaConf
    from torch_ctrl.config import require, select
    cfg = OmegaConf.create({"evaluate": {"checkpoint": "???"}})
    with pytest.raises(ConfigError) as exc:
        select(cfg, "evaluate.checkpoint")
    assert str(exc.value) == ("evaluate.checkpoint is required: it has no value; set it on the "
                              "command line, evaluate.checkpoint=...")
    with pytest.raises(ConfigError, match=r"^evaluate.checkpoint is required \(a path\): set "
                                          r"it on the command line, evaluate.checkpoint=...$"):
        require(cfg, "evaluate.checkpoint", lambda v: True, "a path")
