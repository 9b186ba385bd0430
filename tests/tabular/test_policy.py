import torch

from torch_ctrl.tabular.policy import epsilon_greedy, greedy_mask, pick


def _uniforms(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(n, generator=g, dtype=torch.float64), torch.rand(n, generator=g,
                                                                        dtype=torch.float64)


def test_pick_chooses_uniformly_among_true():
    mask = torch.tensor([[False, True, False, True]]).expand(40_000, -1)
    index = pick(mask, _uniforms(40_000)[0])
    counts = torch.bincount(index, minlength=4)
    assert counts[0] == 0 and counts[2] == 0
    assert abs(counts[1].item() / 40_000 - 0.5) < 0.01


def test_epsilon_zero_is_greedy_with_random_ties():
    q = torch.tensor([[0.0, 1.0, 1.0]]).expand(20_000, -1)
    u = epsilon_greedy(q, 0.0, *_uniforms(20_000))
    counts = torch.bincount(u, minlength=3)
    assert counts[0] == 0 and abs(counts[1].item() / 20_000 - 0.5) < 0.015


def test_epsilon_explores_non_greedy_actions_only():
    """Eq. 2.26: with probability epsilon the action differs from the greedy one."""
    q = torch.tensor([[0.0, 2.0, 1.0]]).expand(50_000, -1)
    u = epsilon_greedy(q, 0.1, *_uniforms(50_000))
    freq = torch.bincount(u, minlength=3).double() / 50_000
    assert torch.allclose(freq, torch.tensor([0.05, 0.9, 0.05], dtype=torch.float64), atol=0.01)


def test_all_tied_explores_among_all():
    q = torch.zeros(3000, 2)
    u = epsilon_greedy(q, 1.0, *_uniforms(3000))
    assert 0.45 < u.double().mean() < 0.55
    assert greedy_mask(q).all()
