"""Each reward of thesis 7.2 matches its formula; termination penalties."""

from __future__ import annotations

import matplotlib.pyplot as plt
import pytest
import torch

from torch_ctrl.systems.docking.rewards import REWARDS
from torch_ctrl.viz.surfaces import reward_figure, reward_grid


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


# Hand-computed from thesis eqs. 7.4-7.6 at (e, de/dt) points of figures 7.4-7.5's grid (41 x 41
# over the bounds |e| <= 0.3 m, |de/dt| <= 0.03 m/s: index k is -0.3 + 0.015 k, -0.03 + 0.0015 k)
SURFACE_POINTS = {  # (k_e, k_ed): (e, de/dt), eq. 7.4, eq. 7.5, eq. 7.6
    (40, 40): ((0.3, 0.03), -20 * 0.6, -42 * 0.27, -75 * 0.315 ** 0.5),        # -12, -11.34, -42.09
    (40, 0): ((0.3, -0.03), 0.0, -42 * 0.09, -75 * 0.045 ** 0.5),              # 0, -3.78, -15.91
    (30, 10): ((0.15, -0.015), 0.0, -42 * 0.0225, -75 * 0.01125 ** 0.5),       # 0, -0.945, -7.955
    (0, 20): ((-0.3, 0.0), -20 * 0.3, -42 * 0.09, -75 * 0.3),                  # -6, -3.78, -22.5
    (20, 40): ((0.0, 0.03), -20 * 0.3, -42 * 0.09, -75 * 0.3),                 # -6, -3.78, -22.5
    (20, 20): ((0.0, 0.0), 0.0, 0.0, 0.0),
}


@pytest.mark.parametrize("name,column", [("linear", 1), ("saddle", 2), ("sqrt", 3)])
def test_reward_surfaces_match_eqs_7_4_to_7_6_by_hand(name, column):
    """Figures 7.4-7.5 (and eq. 7.6's surface) draw ``reward_grid``: its values at grid points
    are eqs. 7.4-7.6 computed by hand, and the drawn surface spans that grid's range."""
    e, ed, r = reward_grid(name, 0.3, 0.03, resolution=41)
    for (i, j), row in SURFACE_POINTS.items():
        point, want = row[0], row[column]
        assert (e[i, j].item(), ed[i, j].item()) == pytest.approx(point, abs=1e-12)
        assert r[i, j].item() == pytest.approx(want, abs=1e-9)
    fig = reward_figure(name, 0.3, 0.03)
    try:
        ax = fig.axes[0]
        assert ax.get_zlim()[1] == pytest.approx(r.max().item())   # the top of the surface: 0
        low, high = ax.collections[0].norm.vmin, ax.collections[0].norm.vmax
        assert r.min().item() <= low < high <= r.max().item()
    finally:
        plt.close(fig)
