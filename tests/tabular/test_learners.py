import pytest
import torch

from torch_ctrl.systems.random_walk import random_walk_mdp
from torch_ctrl.tabular.learners import PengQ, SarsaLambda, TDLambda, WatkinsQ, make_learner
from torch_ctrl.tabular.policy import uniform_policy

L = torch.tensor  # shorthand for (P,) index tensors


def _mdp():
    return random_walk_mdp()


def test_td0_update_is_eq_2_28():
    mdp = _mdp()
    td = TDLambda(mdp, 1, alpha=0.1, gamma=1.0, lam=0.0, pi=uniform_policy(mdp))
    td.table[0] = torch.tensor([0, .2, .4, .5, .6, .8, 0], dtype=torch.float64)
    td.update(L([5]), L([1]), L([1.0]).double(), L([6]), L([0]), L([True]), L([1.0]).double())
    assert td.table[0, 5].item() == pytest.approx(0.8 + 0.1 * (1.0 + 0.0 - 0.8))
    td.update(L([3]), L([0]), L([0.0]).double(), L([2]), L([0]), L([False]), L([1.0]).double())
    assert td.table[0, 3].item() == pytest.approx(0.5 + 0.1 * (0.4 - 0.5))


def test_watkins_traces_decay_then_cut_on_exploration():
    """Eq. 2.38-2.40: traces decay by gamma*lambda after a greedy u', are zeroed after an
    exploratory one."""
    mdp = _mdp()
    w = WatkinsQ(mdp, 1, alpha=0.5, gamma=0.9, lam=0.8, epsilon=0.1)
    w.table[0, 3] = torch.tensor([0.0, 1.0], dtype=torch.float64)  # greedy at D is right
    one, no = L([1.0]).double(), L([False])
    # step C -right-> D, u' = right (greedy): delta = 0 + 0.9 * 1.0 - 0
    w.update(L([2]), L([1]), L([0.0]).double(), L([3]), L([1]), no, one)
    assert w.table[0, 2, 1].item() == pytest.approx(0.5 * 0.9)
    assert w.trace[0, 2, 1].item() == pytest.approx(0.9 * 0.8)
    # step D -left-> C with u' = left at C, which is exploratory (Q(C) = [0, 0.45])
    q_d_left = w.table[0, 3, 0].item()
    w.update(L([3]), L([0]), L([0.0]).double(), L([2]), L([0]), no, one)
    delta = 0.9 * 0.45 - q_d_left
    assert w.table[0, 3, 0].item() == pytest.approx(q_d_left + 0.5 * delta)
    assert w.table[0, 2, 1].item() == pytest.approx(0.45 + 0.5 * delta * 0.72)
    assert w.trace.abs().max() == 0


def test_sarsa_uses_the_next_action():
    mdp = _mdp()
    s = SarsaLambda(mdp, 1, alpha=0.5, gamma=0.9, lam=0.0, epsilon=0.1)
    s.table[0, 3] = torch.tensor([0.2, 1.0], dtype=torch.float64)
    s.update(L([2]), L([1]), L([0.0]).double(), L([3]), L([0]), L([False]), L([1.0]).double())
    assert s.table[0, 2, 1].item() == pytest.approx(0.5 * 0.9 * 0.2)


def test_peng_update():
    """Traced pairs learn from r + gamma V(x') - V(x), the current pair from the Q-learning
    error."""
    mdp = _mdp()
    p = PengQ(mdp, 1, alpha=0.5, gamma=0.9, lam=1.0, epsilon=0.1)
    p.table[0, 2] = torch.tensor([0.3, 0.1], dtype=torch.float64)
    p.table[0, 3] = torch.tensor([0.0, 1.0], dtype=torch.float64)
    p.trace[0, 1, 1] = 1.0  # B-right visited on the previous step
    p.update(L([2]), L([1]), L([0.0]).double(), L([3]), L([1]), L([False]), L([1.0]).double())
    assert p.table[0, 1, 1].item() == pytest.approx(0.5 * 0.9 * (0.9 - 0.3))
    assert p.table[0, 2, 1].item() == pytest.approx(0.1 + 0.5 * (0.9 - 0.1))
    assert p.trace[0, 2, 1].item() == 1.0 and p.trace[0, 1, 1].item() == pytest.approx(0.9)


def _play(algorithm, lam, epsilon, steps=400, seed=0):
    """Drive a learner on the random walk with a fixed stream of uniforms; return its table."""
    mdp = _mdp()
    learner = make_learner(algorithm, mdp, 2, 0.2, 0.9, lam, epsilon=epsilon)
    g = torch.Generator().manual_seed(seed)
    x = mdp.sample_start(torch.zeros(2, dtype=torch.float64))
    u = learner.act(x, torch.rand(2, 2, generator=g, dtype=torch.float64))
    one = torch.ones(2, dtype=torch.float64)
    for _ in range(steps):
        rand = torch.rand(2, 2, generator=g, dtype=torch.float64)
        x_next, r = mdp.step(x, u, rand[:, 0])
        done = mdp.terminal[x_next]
        u_next = learner.act(x_next, rand)
        learner.update(x, u, r, x_next, u_next, done, one)
        x = torch.where(done, mdp.sample_start(rand[:, 0]), x_next)
        u = torch.where(done, learner.act(x, rand), u_next)
    return learner.table


def test_peng_and_watkins_are_q_learning_at_lambda_zero():
    assert torch.equal(_play("peng", 0.0, 0.1), _play("watkins", 0.0, 0.1))


def test_watkins_equals_sarsa_without_exploration():
    """With epsilon = 0 every u' is greedy: no trace is cut and Q(x', u') = max Q(x', .)."""
    assert torch.allclose(_play("watkins", 0.9, 0.0), _play("sarsa_lambda", 0.9, 0.0))
    assert not torch.allclose(_play("watkins", 0.9, 0.3), _play("sarsa_lambda", 0.9, 0.3))


def test_make_learner_errors():
    mdp = _mdp()
    with pytest.raises(ValueError, match="unknown"):
        make_learner("dyna", mdp, 1, 0.1, 0.9, 0.0, epsilon=0.1)
    with pytest.raises(ValueError, match="needs epsilon"):
        make_learner("watkins", mdp, 1, 0.1, 0.9, 0.0)
    with pytest.raises(ValueError, match="pass pi"):
        make_learner("td_lambda", mdp, 1, 0.1, 0.9, 0.0)
