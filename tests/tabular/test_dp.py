import pytest
import torch

from torch_ctrl.systems.grid_world import grid_world_mdp
from torch_ctrl.systems.random_walk import random_walk_mdp
from torch_ctrl.tabular import dp
from torch_ctrl.tabular.policy import uniform_policy


def test_random_walk_values_are_k_over_six():
    mdp = random_walk_mdp()
    v = dp.policy_evaluation(mdp, uniform_policy(mdp), gamma=1.0)
    expected = torch.tensor([0, 1, 2, 3, 4, 5, 0], dtype=torch.float64) / 6
    assert torch.allclose(v, expected, atol=1e-9)


def test_random_walk_q_star_closed_form():
    mdp = random_walk_mdp()
    q = dp.q_value_iteration(mdp, gamma=0.9)
    right = torch.tensor([0.9 ** k for k in (4, 3, 2, 1, 0)], dtype=torch.float64)
    left = torch.cat([torch.zeros(1, dtype=torch.float64), 0.9 * right[:-1]])
    assert torch.allclose(q[1:-1, 1], right, atol=1e-10)  # 0.6561, 0.729, 0.81, 0.9, 1.0
    assert torch.allclose(q[1:-1, 0], left, atol=1e-10)
    assert q[[0, -1]].abs().max() == 0
    optimal = dp.optimal_actions(q)
    assert optimal[1:-1, 1].all() and not optimal[1:-1, 0].any()


def test_nineteen_state_walk_values():
    """Sutton and Barto's 19-state walk (reward -1 on the left): V(k) = (k - 10) / 10."""
    mdp = random_walk_mdp(19, start="K", left_reward=-1.0)
    v = dp.policy_evaluation(mdp, uniform_policy(mdp), gamma=1.0)
    assert torch.allclose(v[1:-1], torch.arange(-9, 10, dtype=torch.float64) / 10, atol=1e-8)


def test_grid_world_values_of_sutton_barto_figure_4_1():
    mdp = grid_world_mdp()
    v = dp.policy_evaluation(mdp, uniform_policy(mdp), gamma=1.0, tol=1e-11)
    expected = torch.tensor([0, -14, -20, -22, -14, -18, -20, -20, -20, -20, -18, -14,
                             -22, -20, -14, 0], dtype=torch.float64)
    assert torch.allclose(v, expected, atol=1e-7)


def test_grid_world_q_star_is_minus_distance():
    mdp = grid_world_mdp()
    v_star = dp.q_value_iteration(mdp, gamma=1.0).max(-1).values.view(4, 4)
    r, c = torch.meshgrid(torch.arange(4), torch.arange(4), indexing="ij")
    distance = torch.minimum(r + c, 6 - r - c).double()
    assert torch.allclose(v_star, -distance)


def test_policy_evaluation_reports_non_convergence():
    """Always 'up' never leaves the top row of the grid: with gamma = 1 its value diverges."""
    mdp = grid_world_mdp()
    up = torch.zeros(16, 4, dtype=torch.float64)
    up[:, 0] = 1.0
    with pytest.raises(RuntimeError, match="did not converge"):
        dp.policy_evaluation(mdp, up, gamma=1.0, max_sweeps=500)
