"""The end-of-training test (experiments/_final_test.py), the action cost of the TD learner (what
counts as held, where h(u) is charged), and fitted value iteration's learning rate per learner."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import pytest
import torch

from torch_ctrl.ct.action_cost import action_cost
from torch_ctrl.experiments import _final_test as final
from torch_ctrl.systems.plant import ODEPlant
from torch_ctrl.trainers.ct_trainer import CTTrainer


@dataclass(frozen=True)
class Drift(ODEPlant):
    """``x_dot = 1``: always in the goal, failed beyond ``fail_at`` (a trial of 20 steps)."""

    fail_at: float = 100.0
    u_max: float = 1.0
    dt: float = 1.0
    trial_time: float = 20.0
    success_time: float = 5.0
    penalty_reward: float | None = -1.0     # direct use: a number (ODEPlant's None is the task's)
    state_dim: ClassVar[int] = 1
    action_dim: ClassVar[int] = 1
    periodic: ClassVar[tuple[bool, ...]] = (False,)

    @property
    def state_low(self) -> list[float]:
        return [0.0]

    @property
    def state_high(self) -> list[float]:
        return [30.0]

    def f(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return torch.ones_like(x)

    def reward(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return torch.zeros(x.shape[:-1], dtype=x.dtype)

    def initial_state(self, generator: torch.Generator | None) -> torch.Tensor:
        return torch.zeros(1, dtype=torch.float64)

    def failed(self, x: torch.Tensor) -> torch.Tensor:
        return x[..., 0] > self.fail_at

    def goal(self, x: torch.Tensor) -> torch.Tensor:
        return x[..., 0] < 1000


class Constant:
    """A value whose gradient is zero everywhere (the greedy action is 0)."""

    population = 1

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return (0 * x).sum(-1, keepdim=True)


class Push:
    """A policy acting ``u = 0.5`` whatever the value says."""

    u_max, action_dim = 1.0, 1

    def act(self, x, grad_x, noise=None):
        return torch.full((x.shape[0], 1), 0.5, dtype=x.dtype)


@pytest.mark.parametrize("penalty_time, fail_at", [(2.0, 18.5), (0.0, 19.5)])
def test_a_trial_that_failed_near_its_end_does_not_hold(penalty_time, fail_at):
    # the failure's penalty (or the one-off end) makes the trial last its 20 s exactly
    plant = Drift(fail_at=fail_at, penalty_time=penalty_time)
    run = final.greedy_test(plant, Constant(), Push(), 1, torch.float64, torch.device("cpu"))
    assert abs(float(run.metrics["duration"][0]) - 20.0) < 1e-9
    assert float(run.metrics["failed"][0]) == 1
    assert not bool(final.held(plant, run)[0])
    ok = final.greedy_test(Drift(), Constant(), Push(), 1, torch.float64, torch.device("cpu"))
    assert bool(final.held(Drift(), ok)[0])          # the same trial without the failure holds


def test_the_td_learner_charges_the_action_cost_outside_the_penalty_only():
    plant = Drift(fail_at=3.5, penalty_time=3.0)
    env = plant.trials(1, [], torch.float64, "cpu", fixed_start=True)
    cost = action_cost(torch.tensor([[0.5]]), 1.0, 0.1, "atan")
    trainer = CTTrainer(env, None, Push(), None, trials=1,
                        action_cost=lambda u: action_cost(u, 1.0, 0.1, "atan"))
    rewards = []
    trainer.register("post_step", lambda t, tr: rewards.append(float(tr.reward[0])))
    trainer.run()
    assert rewards[:3] == pytest.approx([-float(cost)] * 3)       # the plant's 0, less h(u)
    assert rewards[3:] == pytest.approx([plant.penalty_reward] * 3)   # the penalty, as it is


def test_a_learning_rate_per_learner_keeps_the_population_contract(tmp_path):
    """``learner.lr=[a, b]``: learner ``i`` of the population equals a single run with seed
    ``seed + i`` and ``learner.lr=[lr_i]``, and the two rates give two different learners."""
    from tests.conftest import make_cfg
    from torch_ctrl.experiments import _fvi

    tiny = ("experiment=pendulum_fvi", "dtype=float64", "learner.iterations=2",
            "learner.samples=128", "learner.horizon=4", "learner.epochs=2", "learner.batch=64",
            "learner.test_every=0", "approximator.hidden=[8]")
    both, _, _ = _fvi.build_run(make_cfg(*tiny, "population=2", "seed=3",
                                         "learner.lr=[0.01,0.001]"))
    both.run()
    for i, lr in enumerate((0.01, 0.001)):
        one, _, _ = _fvi.build_run(make_cfg(*tiny, "population=1", f"seed={3 + i}",
                                            f"learner.lr=[{lr}]"))
        one.run()
        for a, b in zip(both.value.parameters(), one.value.parameters()):
            assert torch.allclose(a[i], b[0], atol=1e-12, rtol=0)
    slow = list(both.value.parameters())[0][1]
    single, _, _ = _fvi.build_run(make_cfg(*tiny, "population=1", "seed=4", "learner.lr=0.01"))
    single.run()            # seed 4 at the first learner's rate: not learner 1, the rate counts
    assert not torch.allclose(list(single.value.parameters())[0][0], slow)


@dataclass(frozen=True)
class RandomDrift(Drift):
    """``Drift`` from a random start in ``[0, 10]`` (the learner's generator), failing past 25:
    a trial fails where it starts above 5."""

    fail_at: float = 25.0

    @property
    def random_start(self) -> bool:
        return True

    def initial_state(self, generator: torch.Generator | None) -> torch.Tensor:
        return 10 * torch.rand(1, generator=generator, dtype=torch.float64)


def test_a_several_episode_test_averages_seeded_episodes_the_same_for_every_learner():
    plant, E = RandomDrift(), 6
    run = final.greedy_test(plant, Constant(), Push(), 2, torch.float64, torch.device("cpu"), E)
    starts = [float(10 * torch.rand(1, generator=torch.Generator().manual_seed(
        final.EPISODE_SEED + k), dtype=torch.float64)) for k in range(E)]
    share = sum(s > 5 for s in starts) / E
    assert 0 < share < 1                                         # the seeds differ in outcome
    assert run.metrics["failed"].tolist() == pytest.approx([share, share])
    assert not bool(final.held(plant, run).any())                # some failed
    assert len(run.states[0]) == 2                               # each learner's first episode
    assert float(run.states[0][1, 0]) == pytest.approx(starts[0])


def test_a_several_episode_gymnasium_test_holds_where_its_mean_return_reaches_the_threshold():
    class Gym:                           # a Gymnasium plant's members that held() reads
        goal_name, success_time = "return", -200.0
    m = {"return": torch.tensor([-150.0, -250.0]), "duration": torch.tensor([10.0, 10.0]),
         "success": torch.tensor([0.9, 0.9])}          # 9 of 10 episodes above -200 in both
    assert final.held(Gym(), final.TestRun(2, m, episodes=10)).tolist() == [True, False]
    one = {**m, "success": torch.tensor([1.0, 0.0])}
    assert final.held(Gym(), final.TestRun(2, one)).tolist() == [True, False]   # one episode
