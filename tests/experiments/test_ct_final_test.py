"""The TD learner's final test (``ct``): on a Gymnasium plant ``env.test_episodes`` greedy
episodes per learner, each from its own reset seed, reported as each learner's mean return
(issue 31); on a plant with a fixed start its one test trial. The run's header names the
environment, and the figures name the learner and the action's unit."""

from __future__ import annotations

import math

import pytest
import torch

from tests.conftest import make_cfg
from torch_ctrl import experiments
from torch_ctrl.errors import ConfigError
from torch_ctrl.experiments import _final_test as final
from torch_ctrl.experiments import ct
from torch_ctrl.systems.gym import TEST_SEED, GymPlant

TINY_GYM = ("experiment=gym_pendulum", "population=2", "trials=1", "env.max_episode_steps=20",
            "logger=none", "dtype=float64")


def spy_on_trials(monkeypatch) -> list[tuple[list[int] | None, torch.Tensor]]:
    """Each Gymnasium vector environment the run makes: the reset seeds of its copies
    (``None``: the test start, ``TEST_SEED``) and the return of each copy's first episode,
    recorded as the environment reports it."""
    made: list[tuple[list[int] | None, torch.Tensor]] = []
    trials = GymPlant.trials

    def spy(self, population, generators, dtype, device="cpu", fixed_start=False):
        env = trials(self, population, generators, dtype, device, fixed_start)
        seeds = None if fixed_start else [int(g.initial_seed()) for g in generators]
        first = torch.full((population,), math.nan, dtype=torch.float64)
        step = env.step

        def recording(u, active=None):
            tr = step(u, active)
            new = tr.ended & first.isnan()
            first[new] = tr.metrics["return"][new].double()
            return tr
        env.step = recording
        made.append((seeds, first))
        return env
    monkeypatch.setattr(GymPlant, "trials", spy)
    return made


def test_a_gymnasium_plants_final_test_is_the_mean_of_seeded_episodes(monkeypatch, tmp_path,
                                                                      capsys):
    E = 3
    cfg = make_cfg(*TINY_GYM, f"env.test_episodes={E}")
    experiments.validate(cfg)
    made = spy_on_trials(monkeypatch)
    summary = ct.run(cfg, tmp_path)
    seeds = [s for s, _ in made]
    assert seeds == [[0, 1], None, *[[final.EPISODE_SEED + k] * 2 for k in range(E)]]
    test, episodes = made[1][1], torch.stack([r for _, r in made[2:]], 1)    # (P, E)
    assert summary["test_return"] == pytest.approx(test.tolist(), abs=1e-12)  # the TEST_SEED trial
    assert summary["final_test_episodes"] == E
    assert summary["final_test_return"] == pytest.approx(episodes.mean(1).tolist(), abs=1e-4)
    assert len(set(episodes[0].tolist())) == E                # the episodes start apart
    assert summary["final_test_return"] != pytest.approx(summary["test_return"], abs=1e-3)
    out = capsys.readouterr().out
    assert "Pendulum-v1: population 2, 1 trials" in out and "GymPlant" not in out


def test_the_gymnasium_default_is_ten_episodes_and_learner_i_is_the_run_of_seed_plus_i(tmp_path):
    both = ct.run(make_cfg(*TINY_GYM), tmp_path / "both")
    assert both["final_test_episodes"] == 10 and TEST_SEED != final.EPISODE_SEED
    one = ct.run(make_cfg(*TINY_GYM[:-1], "dtype=float64", "population=1", "seed=1"),
                 tmp_path / "one")
    assert one["final_test_return"][0] == both["final_test_return"][1]
    assert one["final_held"][0] == both["final_held"][1]


def test_a_plant_with_a_fixed_start_keeps_its_one_test_trial(tmp_path, capsys):
    cfg = make_cfg("population=2", "trials=1", "env.trial_time=1.0", "logger=none",
                   "dtype=float64")
    summary = ct.run(cfg, tmp_path)
    assert summary["final_test_episodes"] == 1
    assert summary["final_test_t_up"] == pytest.approx(summary["test_t_up"], abs=1e-4)
    assert "Pendulum: population 2" in capsys.readouterr().out


@pytest.mark.parametrize("value", ["0", "1.5", "true"])
def test_env_test_episodes_must_be_a_positive_integer(value):
    with pytest.raises(ConfigError, match="env.test_episodes"):
        experiments.validate(make_cfg(*TINY_GYM, f"env.test_episodes={value}"))


class Figures:
    """A logger that keeps the figures it is given."""

    def __init__(self) -> None:
        self.figures: dict = {}

    def figure(self, tag, fig, step=None) -> None:
        self.figures[tag] = fig


@pytest.mark.parametrize("env, label", [("pendulum", "torque u [N m]"),
                                        ("cartpole", "force u [N]")])
def test_the_figures_name_the_learner_and_the_action_unit(env, label):
    cfg = make_cfg(f"env={env}", "population=2", "trials=1", "env.trial_time=0.5",
                   "logger=none")
    trainer, _ = ct.build_run(cfg)
    trainer.run()
    test = ct.run_test_trial(trainer)
    logger = Figures()
    ct.figures(logger, trainer, test, 1, learner=1)
    trial = logger.figures["figures/test_trial"]
    assert "learner 1" in trial.axes[0].get_title()
    action = logger.figures["figures/test_action"].axes[0]
    assert action.get_ylabel() == label and "learner 1" in action.get_title()
    if env == "cartpole":                     # the track's ends dotted on x
        assert [line.get_ydata()[0] for line in trial.axes[0].lines[1:]] == [-2.4, 2.4]


@pytest.mark.parametrize("overrides, floor", [
    (["init=lqr"], 0.0),                                   # cos(theta): positive at the goal
    (["init=lqr", "init.floor=-0.5"], -0.5)])              # given: it wins
def test_the_lqr_floor_default_keeps_a_positive_goal_reward_at_zero(overrides, floor):
    from torch_ctrl.experiments import _plant
    cfg = make_cfg(*overrides)
    assert _plant.lqr_floor(cfg, _plant.build_plant(cfg)) == floor


class AtMostZero:
    """A reward at most 0, 0 at the goal: ``-(x0^2 + x1^2) / 4`` over ``[-2, 2]^2``."""

    action_dim, state_low, state_high, state_dim = 1, (-2.0, -2.0), (2.0, 2.0), 2
    goal_state = (0.0, 0.0)

    @staticmethod
    def reward(x, u):
        return -(x ** 2).sum(-1) / 4


def test_the_lqr_floor_of_a_reward_at_most_zero_is_tau_v_times_its_lowest():
    from torch_ctrl.experiments import _plant
    cfg = make_cfg("init=lqr", "learner.tau_v=2.0", "init.grid_points=5")
    assert cfg.init.floor is None
    assert _plant.lqr_floor(cfg, AtMostZero()) == pytest.approx(2.0 * -2.0)   # the corners
