import pytest
import torch

from torch_ctrl.systems.finite_mdp import FiniteMDP, sample_categorical
from torch_ctrl.systems.random_walk import random_walk_mdp, state_names


def test_sample_categorical_matches_probabilities():
    probs = torch.tensor([0.2, 0.0, 0.5, 0.3], dtype=torch.float64)
    rand = torch.rand(200_000, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    index = sample_categorical(probs.expand(len(rand), -1), rand)
    freq = torch.bincount(index, minlength=4).double() / len(rand)
    assert torch.allclose(freq, probs, atol=5e-3)
    assert freq[1] == 0


def test_sample_categorical_edges():
    probs = torch.tensor([[0.0, 1.0, 0.0]] * 3)
    assert sample_categorical(probs, torch.tensor([0.0, 0.5, 0.999999])).tolist() == [1, 1, 1]


def test_random_walk_layout():
    mdp = random_walk_mdp()
    assert mdp.state_names == ("A", "B", "C", "D", "E", "F", "G")
    assert mdp.terminal.tolist() == [True, False, False, False, False, False, True]
    assert mdp.start.tolist() == [0, 0, 1, 0, 0, 0, 0]
    x = torch.tensor([1, 1, 5, 5])
    u = torch.tensor([0, 1, 0, 1])
    x_next, r = mdp.step(x, u, torch.rand(4))
    assert x_next.tolist() == [0, 2, 4, 6]
    assert r.tolist() == [0, 0, 0, 1]
    assert len(state_names(30)) == 32 and state_names(30)[0] == "S0"


def test_random_walk_rejects_bad_start():
    with pytest.raises(ValueError, match="start='A'"):
        random_walk_mdp(start="A")


def _parts():
    mdp = random_walk_mdp()
    return dict(transitions=mdp.transitions, rewards=mdp.rewards, terminal=mdp.terminal,
                start=mdp.start, state_names=mdp.state_names, action_names=mdp.action_names)


@pytest.mark.parametrize("change, message", [
    (lambda p: p.update(transitions=p["transitions"][:, :, :3]), "transitions has shape"),
    (lambda p: p.update(transitions=p["transitions"] * 0.5), "must sum to 1"),
    (lambda p: p.update(start=torch.ones(7, dtype=torch.float64) / 7), "terminal state"),
    (lambda p: p.update(start=p["start"] * 2), "start must sum to 1"),
    (lambda p: p.update(terminal=p["terminal"].int()), "bool"),
])
def test_finite_mdp_validation(change, message):
    parts = _parts()
    change(parts)
    with pytest.raises(ValueError, match=message):
        FiniteMDP(**parts)
