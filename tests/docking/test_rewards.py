"""Each reward of thesis 7.2 matches its formula; termination penalties."""

from __future__ import annotations

import torch

from torch_ctrl.systems.docking.rewards import REWARDS


def test_rewards_match_their_formulas():
    e = torch.tensor([0.1, -0.02, 0.0, 0.25], dtype=torch.float64)
    ed = torch.tensor([-0.005, 0.01, 0.02, 0.0], dtype=torch.float64)
    want = {
        "linear": [-(1 / 0.05) * abs(a + 10 * b) for a, b in zip(e.tolist(), ed.tolist())],
        "saddle": [-42 * (a * a + 10 * a * b + 100 * b * b) for a, b in zip(e.tolist(), ed.tolist())],
        "sqrt": [-75 * (a * a + 15 * a * b + 100 * b * b) ** 0.5
                 for a, b in zip(e.tolist(), ed.tolist())],
    }
    for name, (fn, _) in REWARDS.items():
        torch.testing.assert_close(fn(e, ed), torch.tensor(want[name], dtype=torch.float64))
    assert REWARDS["linear"][0](e, ed)[0].item() == -(1 / 0.05) * abs(0.1 - 0.05)


def test_termination_penalties():
    """Thesis 7.2: -15 (eq. 7.4) and -25 (eq. 7.5); the thesis gives none for eq. 7.6, whose
    penalty is that of 7.5 (an assumption, docs/docking.md)."""
    assert {name: penalty for name, (_, penalty) in REWARDS.items()} == {
        "linear": -15.0, "saddle": -25.0, "sqrt": -25.0}
