"""First-visit Monte Carlo (2.2.2), Dyna-Q (2.4) and Q-KOHEN (2.5): a hand-computed step each,
convergence to the exact values on the random walk, and the population contract."""

import math

import pytest
import torch

from torch_ctrl.som.lattice import Lattice
from torch_ctrl.som.schedules import Schedule
from torch_ctrl.systems.grid_world import grid_world_mdp
from torch_ctrl.systems.random_walk import random_walk_mdp
from torch_ctrl.tabular import dp
from torch_ctrl.tabular.episodes import run_episodes, settled_after
from torch_ctrl.tabular.learners import make_learner
from torch_ctrl.tabular.policy import uniform_policy
from torch_ctrl.tabular.q_kohen import QKohen
from torch_ctrl.tabular.uniforms import PerLearnerUniforms

L = torch.tensor
ONE, DONE, GOING = L([1.0]).double(), L([True]), L([False])
B, C, D, E, F, G = 1, 2, 3, 4, 5, 6
LEFT, RIGHT = 0, 1


def _step(learner, x, u, r, x_next, done):
    learner.update(L([x]), L([u]), L([float(r)]).double(), L([x_next]), L([0]), L([done]), ONE)


def test_monte_carlo_first_visit_returns_at_episode_end():
    """Episode C D C D E F G (reward 1 on entering G), gamma 0.9: first visits of C, D, E, F at
    steps 0, 1, 4, 5, so their returns are 0.9^5, 0.9^4, 0.9, 1 (eq. 2.5); eq. 2.27 with
    alpha 0.5 at the end of the episode, nothing before it; B is not visited."""
    mdp = random_walk_mdp()
    mc = make_learner("monte_carlo", mdp, 1, 0.5, 0.9, pi=uniform_policy(mdp))
    path = [C, D, C, D, E, F, G]
    for x, x_next in zip(path[:-2], path[1:-1]):
        _step(mc, x, RIGHT if x_next > x else LEFT, 0, x_next, False)
        assert (mc.table == 0).all()
    _step(mc, F, RIGHT, 1, G, True)
    expected = torch.zeros(7, dtype=torch.float64)
    expected[[C, D, E, F]] = 0.5 * torch.tensor([0.9**5, 0.9**4, 0.9, 1.0], dtype=torch.float64)
    assert torch.allclose(mc.table[0], expected)
    # a second episode C B A (return 0 everywhere): C moves half way back to 0, D keeps its value
    _step(mc, C, LEFT, 0, B, False)
    _step(mc, B, LEFT, 0, 0, True)
    assert mc.table[0, C].item() == pytest.approx(0.25 * 0.9**5)
    assert mc.table[0, D].item() == pytest.approx(0.5 * 0.9**4)
    assert mc.table[0, B].item() == 0.0


def test_monte_carlo_sample_average():
    """alpha = None: V(x) is the mean of the first-visit returns of the episodes that visited x."""
    mdp = random_walk_mdp()
    mc = make_learner("monte_carlo", mdp, 1, None, 1.0, pi=uniform_policy(mdp))
    for _ in range(2):                      # C D E F G: return 1 for each
        for x in (C, D, E):
            _step(mc, x, RIGHT, 0, x + 1, False)
        _step(mc, F, RIGHT, 1, G, True)
    _step(mc, C, LEFT, 0, B, False)          # C B A: return 0
    _step(mc, B, LEFT, 0, 0, True)
    assert mc.table[0, C].item() == pytest.approx(2 / 3)
    assert mc.table[0, D].item() == pytest.approx(1.0)
    assert mc.table[0, B].item() == pytest.approx(0.0) and mc.visits[0, B].item() == 1.0


@pytest.mark.learning
def test_monte_carlo_learns_k_over_six():
    """Sample-average first-visit MC is unbiased: after 300 episodes the population mean of
    100 learners is within 0.01 of 1/6 .. 5/6 (its standard error is about 0.003)."""
    mdp = random_walk_mdp()
    pi = uniform_policy(mdp)
    mc = make_learner("monte_carlo", mdp, 100, None, 1.0, pi=pi)
    truth = dp.policy_evaluation(mdp, pi, 1.0)
    record = run_episodes(mdp, mc, 300, PerLearnerUniforms(0, 100, 4), truth)
    true = torch.arange(1, 6, dtype=torch.float64) / 6
    assert (mc.table.mean(0)[1:-1] - true).abs().max() < 0.01
    assert record.rms_error[:, -1].mean() < 0.5 * record.rms_error[:, 9].mean()


def test_dyna_q_planning_step_by_hand():
    """Real step C -right-> D (r = 0) with Q(D, right) = 1, alpha 0.1, gamma 0.9: Q-learning gives
    Q(C, right) = 0.09; the model has seen only that transition, so the one planning step
    replays it: Q(C, right) = 0.09 + 0.1 (0.9 - 0.09) = 0.171."""
    mdp = random_walk_mdp()
    dyna = make_learner("dyna_q", mdp, 1, 0.1, 0.9, epsilon=0.1, planning_steps=1, seed=3)
    dyna.table[0, D, RIGHT] = 1.0
    _step(dyna, C, RIGHT, 0, D, False)
    assert dyna.table[0, C, RIGHT].item() == pytest.approx(0.171)
    assert dyna.counts[0, C, RIGHT, D].item() == 1.0 and dyna.counts.sum().item() == 1.0
    # an inactive learner neither learns nor plans
    dyna.update(L([D]), L([RIGHT]), L([0.0]).double(), L([E]), L([0]), GOING, L([0.0]).double())
    assert dyna.table[0, C, RIGHT].item() == pytest.approx(0.171)
    assert dyna.counts.sum().item() == 1.0


def test_dyna_q_model_is_the_maximum_likelihood_one():
    """Two transitions from (C, right): to D with reward 0 (twice) and to B with reward 3 (once).
    Planning draws x' = D with probability 2/3 and returns the mean reward of (x, u, x')."""
    mdp = random_walk_mdp()
    n = 3000
    dyna = make_learner("dyna_q", mdp, n, 1.0, 0.0, epsilon=0.1, planning_steps=1, seed=0)
    dyna.counts[:, C, RIGHT, D], dyna.counts[:, C, RIGHT, B] = 2.0, 1.0
    dyna.reward_sums[:, C, RIGHT, B] = 3.0
    dyna._plan(torch.rand(n, 3, generator=torch.Generator().manual_seed(0),
                          dtype=torch.float64), torch.ones(n, dtype=torch.float64),
               dyna.counts.sum(-1) > 0)
    # alpha 1, gamma 0: Q(C, right) becomes the simulated reward, 0 or 3
    got = dyna.table[:, C, RIGHT]
    assert set(got.tolist()) == {0.0, 3.0}
    assert (got == 3.0).double().mean().item() == pytest.approx(1 / 3, abs=0.03)


def test_dyna_q_without_planning_is_q_learning():
    mdp = random_walk_mdp()
    q_star = dp.q_value_iteration(mdp, 0.9)

    def run(algorithm, **kw):
        learner = make_learner(algorithm, mdp, 5, 0.1, 0.9, epsilon=0.1, **kw)
        run_episodes(mdp, learner, 50, PerLearnerUniforms(0, 5, 4), q_star)
        return learner.table

    q_learning = run("watkins", lam=0.0)
    assert torch.equal(run("dyna_q", planning_steps=0), q_learning)
    assert not torch.equal(run("dyna_q", planning_steps=2), q_learning)


def _control(learner, mdp, episodes, population, gamma=0.9):
    q_star = dp.q_value_iteration(mdp, gamma)
    record = run_episodes(mdp, learner, episodes, PerLearnerUniforms(0, population, 4), q_star,
                          dp.optimal_actions(q_star))
    return record


@pytest.mark.learning
def test_dyna_q_reaches_q_star_in_fewer_episodes_than_q_learning():
    mdp = random_walk_mdp()
    dyna = make_learner("dyna_q", mdp, 20, 0.1, 0.9, epsilon=0.1, planning_steps=5)
    q = make_learner("watkins", mdp, 20, 0.1, 0.9, 0.0, epsilon=0.1)
    settle_dyna = settled_after(_control(dyna, mdp, 150, 20).rms_error < 0.01)
    settle_q = settled_after(_control(q, mdp, 150, 20).rms_error < 0.01)
    assert (settle_dyna > 0).all()           # every Dyna-Q table within 0.01 of Q* by 150
    assert (settle_q < 0).all()              # Q-learning needs about 450 episodes
    q_star = dp.q_value_iteration(mdp, 0.9)
    assert (dyna.table - q_star).abs().max() < 0.01


@pytest.mark.learning
def test_dyna_q_finds_the_grid_world_shortest_paths():
    mdp = grid_world_mdp()
    dyna = make_learner("dyna_q", mdp, 10, 0.3, 0.9, epsilon=0.2, planning_steps=5)
    record = _control(dyna, mdp, 60, 10)
    assert (settled_after(record.greedy_optimal) > 0).all()


@pytest.mark.learning
def test_monte_carlo_evaluates_the_grid_world():
    mdp = grid_world_mdp(3, 3)
    pi = uniform_policy(mdp)
    v = dp.policy_evaluation(mdp, pi, 1.0)   # 0 at the corners, -6 .. -9 elsewhere
    mc = make_learner("monte_carlo", mdp, 20, None, 1.0, pi=pi)
    run_episodes(mdp, mc, 200, PerLearnerUniforms(0, 20, 4), v)
    assert (mc.table.mean(0) - v).abs().max() < 0.3


def _q_kohen(mdp, population, rows, cols, epsilon, alpha=0.1, som_steps=2000, seed=0,
             width=(3.0, 0.1), som_alpha=(0.5, 0.02)):
    return QKohen(mdp, population, alpha, 0.9, epsilon, Lattice(rows, cols, "rectangular"),
                  Schedule("exponential", *width), Schedule("exponential", *som_alpha),
                  som_steps, seed)


def test_q_kohen_step_by_hand():
    """Three neurons in a row (lattice distances 1, 2 from neuron 0), sigma 1, alpha 0.5, the
    map's rate 0.4. Neuron 0 sits on (C, right) = (2, +1), neuron 1 on (D, right) = (3, +1),
    neuron 2 on (C, left) = (2, -1), which is also the nearest to (D, left) = (3, -1).
    Step C -right-> D, r = 0: target 0 + 0.9 max(q_1, q_2) = 0.45; q_i moves towards it by
    0.5 n_ci with n = (1, e^-1/2, e^-2) (eq. 4.6); m_i towards (2, +1) by 0.4 n_ci (eq. 4.3)."""
    mdp = random_walk_mdp()
    qk = _q_kohen(mdp, 1, 1, 3, 0.1, alpha=0.5, width=(1.0, 0.5), som_alpha=(0.4, 0.1),
                  som_steps=10)
    qk.weights[0] = torch.tensor([[2.0, 1.0], [3.0, 1.0], [2.0, -1.0]], dtype=torch.float64)
    qk.q[0] = torch.tensor([0.2, 0.5, 0.0], dtype=torch.float64)
    qk.quantize()
    assert qk.winners[0, C].tolist() == [2, 0] and qk.winners[0, D].tolist() == [2, 1]
    assert qk.table[0, D].tolist() == [0.0, 0.5] and qk.table[0, G].tolist() == [0.0, 0.0]
    _step(qk, C, RIGHT, 0, D, False)
    n = torch.tensor([1.0, math.exp(-0.5), math.exp(-2.0)], dtype=torch.float64)
    q = torch.tensor([0.2, 0.5, 0.0], dtype=torch.float64)
    assert torch.allclose(qk.q[0], q + 0.5 * n * (0.45 - q))
    expected = torch.tensor([[2.0, 1.0], [3.0 - 0.4 * n[1], 1.0], [2.0, -1.0 + 0.8 * n[2]]],
                            dtype=torch.float64)
    assert torch.allclose(qk.weights[0], expected)
    assert qk.steps.tolist() == [1]
    assert qk.table[0, C, RIGHT].item() == pytest.approx(0.2 + 0.5 * 0.25)


@pytest.mark.learning
def test_q_kohen_reaches_q_star_on_the_random_walk():
    """21 neurons for the walk's 10 pairs, exploring with epsilon 0.5 (Q-learning is
    off-policy): the map gives every pair a neuron of its own and the table converges to Q*
    for most seeds; the learners whose map still shares a neuron are the ones that miss."""
    mdp = random_walk_mdp()
    qk = _q_kohen(mdp, 10, 3, 7, 0.5)
    # 350 episodes (was 500): the last resolved table settles within 0.01 at episode 298; the
    # map has finished its 2,000 steps by then (2,612-2,858 steps), the same pairs resolved
    record = _control(qk, mdp, 350, 10)
    resolved = qk.shared_pairs() == 0
    converged = record.rms_error[:, -1] < 0.01
    assert resolved.sum() >= 8
    assert converged[resolved].all() and not converged[~resolved].any()
    assert (settled_after(record.greedy_optimal) > 0).all()


@pytest.mark.learning
def test_q_kohen_with_fewer_neurons_than_pairs_cannot_hold_q_star():
    """Five neurons for ten pairs: pairs must share neurons (the quantization error of 2.5)."""
    mdp = random_walk_mdp()
    qk = _q_kohen(mdp, 5, 1, 5, 0.5, som_steps=500)
    record = _control(qk, mdp, 150, 5)
    assert (qk.shared_pairs() >= 5).all()
    assert (record.rms_error[:, -1] > 0.05).all()


def _run(mdp, algorithm, seed, population, episodes=30):
    q_star = dp.q_value_iteration(mdp, 0.9)
    optimal = dp.optimal_actions(q_star)
    pi = uniform_policy(mdp)
    if algorithm == "monte_carlo":
        learner = make_learner(algorithm, mdp, population, None, 0.9, pi=pi)
        truth, optimal = dp.policy_evaluation(mdp, pi, 0.9), None
    elif algorithm == "dyna_q":
        learner = make_learner(algorithm, mdp, population, 0.2, 0.9, epsilon=0.2,
                               planning_steps=3, seed=seed)
        truth = q_star
    else:
        learner = _q_kohen(mdp, population, 2, 4, 0.2, alpha=0.2, som_steps=100, seed=seed)
        truth = q_star
    record = run_episodes(mdp, learner, episodes,
                          PerLearnerUniforms(seed, population, 4, block=64), truth, optimal)
    return learner.table, record


@pytest.mark.parametrize("algorithm", ["monte_carlo", "dyna_q", "q_kohen"])
@pytest.mark.parametrize("make_mdp", [random_walk_mdp, lambda: grid_world_mdp(3, 3, slip=0.2)],
                         ids=["random_walk", "grid_world"])
def test_learner_i_is_the_population_one_run_with_seed_plus_i(algorithm, make_mdp):
    mdp = make_mdp()
    table, record = _run(mdp, algorithm, seed=7, population=3)
    for i in range(3):
        table_i, record_i = _run(mdp, algorithm, seed=7 + i, population=1)
        assert torch.equal(table[i], table_i[0])
        assert torch.equal(record.rms_error[i], record_i.rms_error[0])
        assert torch.equal(record.length[i], record_i.length[0])
    assert not torch.equal(table[0], table[1])
