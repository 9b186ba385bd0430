import pytest
import torch

from torch_ctrl.systems.random_walk import random_walk_mdp
from torch_ctrl.tabular import dp
from torch_ctrl.tabular.episodes import settled_after, greedy_is_optimal, rms_error


def test_episodes_to_optimal_counts_from_the_last_failure():
    flags = torch.tensor([[False, True, False, True, True],
                          [True, True, True, True, True],
                          [True, True, True, True, False]])
    assert settled_after(flags).tolist() == [4, 1, -1]


def test_greedy_is_optimal_rejects_ties_with_a_wrong_action():
    mdp = random_walk_mdp()
    optimal = dp.optimal_actions(dp.q_value_iteration(mdp, 0.9))
    q = torch.zeros(3, 7, 2, dtype=torch.float64)
    q[1, 1:-1, 1] = 1.0
    q[2, 1:-1, 1] = 1.0
    q[2, 3, 0] = 2.0  # wrong at D
    assert greedy_is_optimal(q, optimal, mdp.terminal).tolist() == [False, True, False]


def test_rms_error_ignores_terminal_states():
    terminal = torch.tensor([True, False, False, True])
    table = torch.tensor([[9.0, 1.0, 3.0, -9.0]])
    assert rms_error(table, torch.zeros(4), terminal).item() == pytest.approx(5.0 ** 0.5)
