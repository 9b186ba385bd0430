"""``env.penalty_reward``'s default (docs/plants.md, "penalty_reward"): ``ODEPlant``'s ``None``
is resolved by the ``ct`` task to a penalty that makes failing no better than holding the
region's worst state; an explicit value and a plant class's own default win."""

import math
from dataclasses import dataclass
from typing import ClassVar

import pytest
import torch

from tests.conftest import make_cfg
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments._plant import build_plant
from torch_ctrl.systems.pendulum import Pendulum
from torch_ctrl.systems.plant import ODEPlant, default_penalty_reward

HERE = "tests.experiments.test_penalty_default"


@dataclass(frozen=True)
class Spring8(ODEPlant):
    """The tutorial's kind of plant: a reward at most 0, 0 at the goal, -8 at the region's
    corners (``-(x^2 + v^2)`` on ``|x|, |v| <= 2``), a wall at ``|x| > 2``."""

    u_max: float = 1.0
    dt: float = 0.05
    trial_time: float = 1.0
    success_time: float = 0.5
    state_dim: ClassVar[int] = 2
    action_dim: ClassVar[int] = 1
    periodic: ClassVar[tuple[bool, ...]] = (False, False)
    RULES: ClassVar[dict] = {**ODEPlant.RULES, "u_max": "positive"}
    state_low: ClassVar[tuple[float, ...]] = (-2.0, -2.0)
    state_high: ClassVar[tuple[float, ...]] = (2.0, 2.0)

    def f(self, x, u):
        return torch.stack([x[..., 1], u[..., 0] - x[..., 0]], dim=-1)

    def reward(self, x, u):
        return -(x[..., 0] ** 2 + x[..., 1] ** 2)

    def initial_state(self, generator):
        return torch.tensor([1.5, 0.0], dtype=torch.float64)

    def failed(self, x):
        return x[..., 0].abs() > 2.0

    def goal(self, x):
        return x[..., 0].abs() < 0.2


@dataclass(frozen=True)
class MildSpring(Spring8):
    """The same plant with a penalty of its own, as a class default."""

    penalty_reward: float | None = -0.5


def plant_of(*overrides: str):
    return build_plant(make_cfg("env=custom", *overrides))


@pytest.mark.parametrize("tau_v", [1.0, 2.0])
def test_the_default_makes_failing_no_better_than_the_worst_state(tau_v):
    plant = plant_of(f"env._target_={HERE}.Spring8", f"learner.tau_v={tau_v}")
    r, T = plant.penalty_reward, plant.penalty_time           # 1 s of the rate r, then a restart
    failing = r * tau_v * (1 - math.exp(-T / tau_v))
    assert r < -8.0 < -1.0                                    # below the lowest reward, not -1
    assert failing == pytest.approx(tau_v * -8.0, rel=1e-12)  # worth the worst state held for ever
    assert r == pytest.approx(-8.0 / (1 - math.exp(-1.0 / tau_v)))


def test_a_one_off_penalty_is_the_worst_state_held_for_ever():
    plant = plant_of(f"env._target_={HERE}.Spring8", "+env.penalty_time=0", "learner.tau_v=2")
    assert plant.penalty_reward == pytest.approx(-16.0)


def test_a_reward_near_zero_keeps_at_least_the_pendulum_penalty():
    assert default_penalty_reward(-0.1, 1.0, 1.0) == -1.0
    assert default_penalty_reward(-0.1, 1.0, 0.0) == -1.0


def test_an_explicit_value_wins():
    assert plant_of(f"env._target_={HERE}.Spring8", "+env.penalty_reward=-2").penalty_reward == -2
    assert build_plant(make_cfg("env=pendulum", "env.penalty_reward=-7")).penalty_reward == -7


def test_a_plant_class_default_wins():
    assert plant_of(f"env._target_={HERE}.MildSpring").penalty_reward == -0.5
    assert Pendulum().penalty_reward == -1.0                     # direct Python use unchanged
    assert build_plant(make_cfg("env=pendulum")).penalty_reward == -1.0


def test_null_on_the_command_line_asks_for_the_default():
    plant = build_plant(make_cfg("env=pendulum", "env.penalty_reward=null"))
    assert plant.penalty_reward == pytest.approx(-1.0 / (1 - math.exp(-1.0)))   # cos >= -1


def test_a_bad_tau_v_is_named_before_the_default_is_made():
    with pytest.raises(ConfigError, match="learner.tau_v"):
        plant_of(f"env._target_={HERE}.Spring8", "learner.tau_v=-1")


def test_direct_use_without_a_penalty_says_what_to_do():
    with pytest.raises(ValueError, match="penalty_reward is None"):
        Spring8().trials(1, [torch.Generator()], torch.float64)
    trials = Spring8().with_default_penalty(1.0).trials(1, [torch.Generator()], torch.float64)
    assert trials.plant.penalty_reward < -8.0


def test_a_run_says_the_penalty_it_derived_and_keeps_it_in_its_summary(tmp_path, capsys):
    from torch_ctrl import experiments
    summary = experiments.run(make_cfg("env=pendulum", "env.penalty_reward=null", "trials=1",
                                       "population=1", "env.trial_time=0.5",
                                       "logger.figures=false", "logger.tensorboard=false"),
                              tmp_path)
    derived = -1.0 / (1 - math.exp(-1.0))
    assert summary["penalty_reward_derived"] == pytest.approx(derived)
    assert f"env.penalty_reward: none given, derived {derived:.4g}" in capsys.readouterr().out
    given = experiments.run(make_cfg("env=pendulum", "trials=1", "population=1",
                                     "env.trial_time=0.5", "logger.figures=false",
                                     "logger.tensorboard=false"), tmp_path / "given")
    assert "penalty_reward_derived" not in given                 # the class's -1 was used
