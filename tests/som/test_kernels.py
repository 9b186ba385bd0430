import math

import pytest
import torch

from torch_ctrl.som import kernels
from torch_ctrl.som.lattice import Lattice
from torch_ctrl.som.schedules import Schedule


def test_bubble_matches_eq_4_5():
    d2 = Lattice(5, 5, "hexagonal").distances2()
    h = kernels.bubble(d2, 0.3, 1.5)
    expected = torch.where(d2.sqrt() < 1.5, torch.full_like(d2, 0.3), torch.zeros_like(d2))
    assert torch.equal(h, expected)
    assert int((h[12] > 0).sum()) == 7  # the node and its six neighbours


def test_gaussian_matches_eq_4_6():
    d2 = Lattice(4, 6, "rectangular").distances2()
    alpha, sigma = 0.7, 1.3
    h = kernels.gaussian(d2, alpha, sigma)
    for c, i in [(0, 0), (0, 1), (3, 17), (5, 23)]:
        r2 = float(d2[c, i])
        assert float(h[c, i]) == pytest.approx(alpha * math.exp(-r2 / (2 * sigma ** 2)), rel=1e-12)


def test_unknown_kernel_is_rejected():
    with pytest.raises(ValueError, match="kernel='cone'"):
        kernels.get("cone")


@pytest.mark.parametrize("kind", ["linear", "exponential", "inverse"])
def test_schedules_start_at_start_decrease_and_head_for_end(kind):
    s = Schedule(kind, 2.0, 0.5)
    v = s.values(100)
    assert float(v[0]) == 2.0
    assert bool((v[1:] < v[:-1]).all())
    assert float(v[-1]) == pytest.approx(0.5, rel=0.05)


def test_schedule_formulas():
    k = torch.arange(10, dtype=torch.float64) / 10
    assert torch.allclose(Schedule("linear", 1.0, 0.0).values(10), 1 - k)
    assert torch.allclose(Schedule("exponential", 1.0, 0.1).values(10), 0.1 ** k)
    assert torch.allclose(Schedule("inverse", 1.0, 0.5).values(10), 1 / (1 + k))


def test_bad_schedules_are_rejected():
    with pytest.raises(ValueError, match="needs end > 0"):
        Schedule("exponential", 1.0, 0.0)
    with pytest.raises(ValueError, match="start > 0"):
        Schedule("linear", 0.1, 0.5)
    with pytest.raises(ValueError, match="schedule='cosine'"):
        Schedule("cosine", 1.0, 0.5)
