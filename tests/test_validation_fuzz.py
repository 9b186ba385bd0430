"""Validation fuzz (issue 10): every leaf key of every experiment preset's composed config (and of
the pendulum's group options), set to each of ``-1, 0, nan, inf, true, "x", []``, is refused at
validate time with a ``ConfigError`` naming that key, or the value is inside the key's documented
domain (``DOMAIN``, from docs/config.md and the group YAML comments). No run is started."""

from __future__ import annotations

import fnmatch
import math

import pytest
from omegaconf import OmegaConf

from tests.conftest import TRAINING_PRESETS, make_cfg
from torch_ctrl import experiments
from torch_ctrl.config import leaves
from torch_ctrl.errors import ConfigError

PROBES = (-1, 0, math.nan, math.inf, True, "x", [])
PRESETS = TRAINING_PRESETS
OPTIONS = ("approximator=mlp", "approximator=nrbf_som", "model=nrbf", "model=affine",
           "model=mlp", "monitor=som")
# 5-13 s each on 2 cores, their keys mostly shared with a config of the fast set: -m slow
SLOW = {("experiment=docking_mimo",), ("experiment=pendulum_tuned",), ("experiment=som_figures",),
        *(("experiment=pendulum_thesis", o) for o in ("approximator=nrbf_som", "model=nrbf",
                                                     "model=affine", "model=mlp", "monitor=som"))}
CONFIGS = [pytest.param(c, marks=[pytest.mark.slow] if c in SLOW else []) for c in
           [(f"experiment={p}",) for p in PRESETS] + [
               ("experiment=pendulum_thesis", o) for o in OPTIONS]]

# key pattern -> the probe values (by repr) inside its documented domain
DOMAIN = {
    "seed": {"0"}, "threads": {"0"},                                   # integers >= 0
    "env.friction": {"0"}, "env.penalty_time": {"0"},                  # >= 0
    "env.track_cost": {"0"}, "*planning_steps": {"0"},                 # >= 0
    "env.penalty_reward": {"-1", "0"}, "env.left_reward": {"-1", "0"},  # any finite number
    "env.right_reward": {"-1", "0"},
    "*init_scale": {"0"}, "*learning.eta_v": {"0"}, "learner.eta_v": {"0"},   # >= 0
    "model.eta_m": {"0"}, "policy.exploration.sigma_0": {"0"},
    "policy.exploration.v0": {"-1", "0"}, "policy.exploration.v1": {"-1", "0"},  # v1 > v0
    "*placement.floor": {"0"}, "*alpha.end": {"0"}, "*width.end": {"0"},      # [0, 1), >= 0
    "*.epsilon": {"0"}, "*.gamma": {"0"}, "*.lam": {"0"},                     # [0, 1]
    "learner.name": {"'x'"}, "compare.*.name": {"'x'"},                       # labels
    "logger.checkpoint_every": {"0"}, "logger.progress_every": {"0"},         # 0: off
    "monitor.learner": {"0"},                                                 # [0, population)
    "logger.tensorboard": {"True"}, "logger.figures": {"True"},               # booleans
    "learner.early_stop": {"True"}, "learner.test_trial": {"True"},
    "policy.exploration.enabled": {"True"}, "*.skip": {"True"}, "*.warm_start": {"True"},
    "monitor.include_value": {"True"},
    "trainer.compile": {"True"},                                            # auto, true, false
    "policy.action_cost": {"True"},                                         # boolean
    # learner=fvi (conf/learner/fvi.yaml): shares in [0, 1]; test_every 0: after the last only
    "learner.goal_fraction": {"0"}, "learner.rollout_fraction": {"0"}, "learner.test_every": {"0"},
    # model=fitted (conf/model/fitted.yaml): no exploration, no buffer share, no penalty allowed
    "model.act_noise": {"0"}, "model.buffer_fraction": {"0"}, "model.uncertainty_penalty": {"0"},
    # approximator=goal_peaked: eps, offset >= 0; learn_peak a boolean
    "approximator.eps": {"0"}, "approximator.offset": {"0"}, "approximator.learn_peak": {"True"},
    # docking (docs/docking.md)
    "env.sensor.position_noise": {"0"}, "env.sensor.angle_noise": {"0"},     # >= 0
    "env.sensor.beta": {"0"}, "env.disturbance.random_phase": {"True"},     # [0, 2), boolean
    "policy.init_q": {"-1", "0"}, "policy.epsilon": {"0"},                  # finite, [0, 1]
    "init.fit_seed": {"0"}, "init.floor": {"-1", "0"},                       # integer >= 0, finite
    "env.mismatch.mass": {"0"},                                              # > -1
}


def documented(key: str, value) -> bool:
    return any(fnmatch.fnmatchcase(key, pattern) and repr(value) in values
               for pattern, values in DOMAIN.items())


def probe(cfg, key: str, value) -> str | None:
    """``None`` if ``key=value`` is refused naming the key or documented; else what went wrong."""
    OmegaConf.update(cfg, key, value, merge=False)
    try:
        experiments.validate(cfg)
    except ConfigError as exc:
        return None if key in str(exc) else f"refused without naming the key: {exc}"
    return None if documented(key, value) else "accepted outside its documented domain"


@pytest.mark.parametrize("overrides", CONFIGS, ids=" ".join)
def test_every_leaf_key_refuses_bad_values_naming_the_key(overrides):
    cfg = make_cfg(*overrides)
    raw = leaves(cfg)
    slips, tried = {}, 0
    for key in [*raw, "resume"]:
        for value in PROBES:
            tried += 1
            problem = probe(cfg, key, value)
            if problem:
                slips.setdefault(key, []).append(f"{value!r}: {problem}")
        OmegaConf.update(cfg, key, raw.get(key), merge=False)
    assert tried >= 7 * 20
    assert not slips, slips


def test_documented_values_are_accepted():
    """The other side of the domain table: each documented probe value passes validation."""
    cfg = make_cfg("experiment=pendulum_thesis")
    for key, value in (("env.penalty_reward", -1), ("learner.eta_v", 0), ("seed", 0),
                       ("policy.exploration.v0", 0), ("learner.early_stop", True)):
        OmegaConf.update(cfg, key, value, merge=False)
        experiments.validate(cfg)
