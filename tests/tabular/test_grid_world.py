"""The package is not specific to the random walk: a stochastic grid world (second MDP)."""

import pytest
import torch

from torch_ctrl.systems.grid_world import grid_world_mdp
from torch_ctrl.tabular import dp
from torch_ctrl.tabular.episodes import settled_after, run_episodes
from torch_ctrl.tabular.learners import make_learner
from torch_ctrl.tabular.policy import uniform_policy
from torch_ctrl.tabular.uniforms import PerLearnerUniforms


def test_grid_world_transitions():
    mdp = grid_world_mdp(slip=0.2)
    assert torch.allclose(mdp.transitions.sum(-1), torch.ones(16, 4, dtype=torch.float64))
    # from (1, 1) moving right: 0.8 + 0.05 to (1, 2), 0.05 to each other neighbour
    row = mdp.transitions[5, 1]
    assert row[6].item() == pytest.approx(0.85) and row[1].item() == pytest.approx(0.05)
    # from (0, 1) moving up stays put
    assert mdp.transitions[1, 0, 1].item() == pytest.approx(0.85)
    assert torch.allclose(mdp.start, (~mdp.terminal).double() / 14)


def test_grid_world_sampled_start_and_steps_match_probabilities():
    mdp = grid_world_mdp(slip=0.2)
    g = torch.Generator().manual_seed(0)
    n = 100_000
    x_next, r = mdp.step(torch.full((n,), 5), torch.full((n,), 1),
                         torch.rand(n, generator=g, dtype=torch.float64))
    freq = torch.bincount(x_next, minlength=16).double() / n
    assert torch.allclose(freq, mdp.transitions[5, 1], atol=5e-3)
    assert (r == -1).all()
    starts = mdp.sample_start(torch.rand(n, generator=g, dtype=torch.float64))
    assert not mdp.terminal[starts].any()


def _control(algorithm, mdp, episodes):
    q_star = dp.q_value_iteration(mdp, 0.9)
    learner = make_learner(algorithm, mdp, 20, 0.3, 0.9, 0.5, epsilon=0.2)
    return run_episodes(mdp, learner, episodes, PerLearnerUniforms(0, 20, 4), q_star,
                        dp.optimal_actions(q_star))


@pytest.mark.learning
@pytest.mark.parametrize("algorithm", ["watkins", "peng"])
def test_q_lambda_finds_the_shortest_paths(algorithm):
    """Deterministic 4x4 grid: the greedy policy becomes optimal in all 14 cells (ties included)."""
    record = _control(algorithm, grid_world_mdp(), 400)
    assert (settled_after(record.greedy_optimal) > 0).double().mean() >= 0.8


@pytest.mark.learning
def test_watkins_learns_q_star_of_the_slippery_grid_world():
    record = _control("watkins", grid_world_mdp(slip=0.1), 300)
    assert record.rms_error[:, -20:].mean() < 0.15 * record.rms_error[:, 0].mean()


@pytest.mark.slow
@pytest.mark.learning
def test_td_lambda_evaluates_the_grid_world():
    mdp = grid_world_mdp(3, 3)
    v = dp.policy_evaluation(mdp, uniform_policy(mdp), 1.0)  # -7 .. -9
    learner = make_learner("td_lambda", mdp, 20, 0.02, 1.0, 0.5, pi=uniform_policy(mdp))
    run_episodes(mdp, learner, 1500, PerLearnerUniforms(0, 20, 4), v)
    assert (learner.table.mean(0) - v).abs().max() < 0.3
