"""R-transform: aligned attitude gives e_rtrans == e_p2p; misalignment adds d_c rho."""

from __future__ import annotations

import torch

from tests.docking.helpers import params
from torch_ctrl.systems.docking import geometry


def test_aligned_attitude_gives_rtrans_equal_p2p():
    p = params()
    gen = torch.Generator().manual_seed(0)
    w = 0.1 * torch.randn(5, 2, generator=gen, dtype=torch.float64)
    w_d = 0.001 * torch.randn(5, 2, generator=gen, dtype=torch.float64)
    x = geometry.aligned_state(w, w_d, p)
    x[:, 1:3] += 0.2 * torch.randn(5, 2, generator=gen, dtype=torch.float64)  # lateral offsets
    x[:, 7:9] += 0.01 * torch.randn(5, 2, generator=gen, dtype=torch.float64)
    z, z_d = geometry.measured(x, w, w_d, p)
    m = geometry.loop_matrix(p, torch.float64)
    e, e_d = z @ m.T, z_d @ m.T
    torch.testing.assert_close(e[:, 1:3], -z[:, 1:3])          # e_rtrans == e_p2p
    torch.testing.assert_close(e_d[:, 1:3], -z_d[:, 1:3])
    assert e[:, 1:3].abs().min() > 1e-4                         # and they are not trivially 0


def test_misalignment_separates_rtrans_from_p2p_by_port_arm():
    p = params()
    w = torch.tensor([[0.05, -0.03]], dtype=torch.float64)
    x = geometry.aligned_state(w, torch.zeros_like(w), p)
    z0, _ = geometry.measured(x, w, torch.zeros_like(w), p)
    torch.testing.assert_close(z0, torch.tensor([[p.hold_distance, 0, 0, 0, 0, 0]],
                                                dtype=torch.float64))
    x[:, 4] += 1e-3                                             # yaw the chaser by 1 mrad
    z, _ = geometry.measured(x, w, torch.zeros_like(w), p)
    e = z @ geometry.loop_matrix(p, torch.float64).T
    e_p2p = -z[:, 1]
    torch.testing.assert_close(e_p2p, torch.tensor([-p.port_arm * 1e-3], dtype=torch.float64))
    torch.testing.assert_close(e[:, 1], torch.zeros(1, dtype=torch.float64), rtol=0, atol=1e-15)
