"""Population contract (docs/architecture.md#population-contract): learner i of a seed-s
population run is the population-1 run with seed s + i, number for number in float64."""

import pytest
import torch

from torch_ctrl.systems.grid_world import grid_world_mdp
from torch_ctrl.systems.random_walk import random_walk_mdp
from torch_ctrl.tabular import dp
from torch_ctrl.tabular.episodes import run_episodes
from torch_ctrl.tabular.learners import make_learner
from torch_ctrl.tabular.policy import uniform_policy
from torch_ctrl.tabular.uniforms import PerLearnerUniforms


def _run(mdp, algorithm, seed, population, episodes=30):
    truth = dp.q_value_iteration(mdp, 0.9)
    optimal = dp.optimal_actions(truth)
    if algorithm == "td_lambda":
        truth, optimal = dp.policy_evaluation(mdp, uniform_policy(mdp), 0.9), None
    learner = make_learner(algorithm, mdp, population, 0.2, 0.9, 0.7, epsilon=0.2,
                           pi=uniform_policy(mdp))
    record = run_episodes(mdp, learner, episodes, PerLearnerUniforms(seed, population, 4, block=64),
                          truth, optimal)
    return learner.table, record


@pytest.mark.parametrize("algorithm", ["td_lambda", "watkins", "sarsa_lambda", "peng"])
@pytest.mark.parametrize("make_mdp", [random_walk_mdp, lambda: grid_world_mdp(3, 3, slip=0.2)],
                         ids=["random_walk", "grid_world"])
def test_learner_i_is_the_population_one_run_with_seed_plus_i(algorithm, make_mdp):
    mdp = make_mdp()
    table, record = _run(mdp, algorithm, seed=7, population=4)
    for i in range(4):
        table_i, record_i = _run(mdp, algorithm, seed=7 + i, population=1)
        assert torch.equal(table[i], table_i[0])
        assert torch.equal(record.rms_error[i], record_i.rms_error[0])
        assert torch.equal(record.length[i], record_i.length[0])
        assert torch.equal(record.returns[i], record_i.returns[0])
        if record.greedy_optimal is not None:
            assert torch.equal(record.greedy_optimal[i], record_i.greedy_optimal[0])
    assert not torch.equal(table[0], table[1])  # the seeds differ


def test_uniform_blocks_do_not_depend_on_population():
    a = PerLearnerUniforms(3, 1, 4, block=5)
    b = PerLearnerUniforms(0, 5, 4, block=5)
    rows_a = torch.stack([a.next() for _ in range(12)])
    rows_b = torch.stack([b.next() for _ in range(12)])
    assert torch.equal(rows_a[:, 0], rows_b[:, 3])
