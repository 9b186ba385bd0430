"""Neuro-fuzzy controller: triangular partition, started as the PD law, learning moves it."""

from __future__ import annotations

import torch

from tests.conftest import make_cfg
from torch_ctrl.experiments.docking import build
from torch_ctrl.fuzzy.partition import TriangularGrid


def test_partition_weights_sum_to_one_and_interpolate_bilinearly():
    grid = TriangularGrid(torch.tensor([-1.0, -0.2, 0.0, 0.5, 1.0], dtype=torch.float64),
                          torch.tensor([-1.0, 0.0, 0.3, 1.0], dtype=torch.float64))
    x = torch.rand(50, 2, generator=torch.Generator().manual_seed(1), dtype=torch.float64) * 2 - 1
    idx, w = grid(x)
    torch.testing.assert_close(w.sum(-1), torch.ones(50, dtype=torch.float64))
    c = grid.vertices()
    f = 3 * c[:, 0] - 2 * c[:, 1] + 0.5 * c[:, 0] * c[:, 1]    # bilinear table
    want = 3 * x[:, 0] - 2 * x[:, 1] + 0.5 * x[:, 0] * x[:, 1]
    torch.testing.assert_close((w * f[idx]).sum(-1), want)


def test_neurofuzzy_starts_as_the_pd_law():
    cfg = make_cfg("experiment=docking_neurofuzzy", "population=3")
    sim, pd, nf = build(cfg)
    gen = torch.Generator().manual_seed(0)
    x = (torch.rand(3, 2, 2, generator=gen, dtype=torch.float64) - 0.5) * 0.4  # no fired vertex saturates
    e = torch.zeros(3, 6, dtype=torch.float64)
    e_d = torch.zeros(3, 6, dtype=torch.float64)
    e[:, 1:3], e_d[:, 1:3] = x[..., 0] * sim.p.error_bound, x[..., 1] * sim.p.rate_bound
    torch.testing.assert_close(nf.greedy(x), pd.act(e, e_d)[:, 1:3])


def test_learning_changes_only_the_fired_rules():
    cfg = make_cfg("experiment=docking_neurofuzzy", "population=2", "policy.n_steps=1")
    _, _, nf = build(cfg)
    q0 = nf.q.clone()
    x = torch.full((2, 2, 2), 0.05, dtype=torch.float64)
    nf.act(x, time=0.0)
    nf.learn(torch.full((2, 2), -1.0, dtype=torch.float64), torch.zeros(2, dtype=torch.bool), x)
    changed = (nf.q != q0)
    assert changed.any(dim=2).all()                 # every learner and axis learned ...
    assert changed.sum(dim=2).max() <= 4            # ... at most its four fired rule-candidates
    assert (nf.q[changed] < q0[changed]).all()      # a negative surprise lowers the quality


def test_learning_reward_is_the_running_reward_times_the_controller_step():
    from torch_ctrl.experiments.docking import step_reward
    from torch_ctrl.systems.docking.simulator import Step
    reward = torch.tensor([[-0.5, -0.2], [-50.0, -50.0]], dtype=torch.float64)
    failed = torch.tensor([False, True])
    step = Step(reward, failed, torch.zeros(2, dtype=torch.bool), True, None)
    torch.testing.assert_close(step_reward(step, 0.02),
                               torch.tensor([[-0.01, -0.004], [-50.0, -50.0]], dtype=torch.float64))
