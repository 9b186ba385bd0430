import math

import pytest
import torch

from torch_ctrl.som.lattice import Lattice


def test_hexagonal_inner_nodes_have_six_neighbours_at_distance_one():
    lattice = Lattice(6, 7, "hexagonal")
    d = lattice.distances2().sqrt()
    row, col = torch.arange(lattice.size) // 7, torch.arange(lattice.size) % 7
    inner = (row > 0) & (row < 5) & (col > 0) & (col < 6)
    near = ((d - 1.0).abs() < 1e-12).sum(1)
    assert torch.equal(near[inner], torch.full((int(inner.sum()),), 6))
    # nothing is closer than 1 apart from the node itself
    off = d + torch.eye(lattice.size) * 10
    assert off.min() == pytest.approx(1.0)
    assert torch.equal(lattice.adjacency().sum(1)[inner], near[inner])


def test_rectangular_inner_nodes_have_four_neighbours_and_diagonals_at_sqrt2():
    lattice = Lattice(4, 5, "rectangular")
    d = lattice.distances2().sqrt()
    inner = 1 * 5 + 2
    assert int(((d[inner] - 1).abs() < 1e-12).sum()) == 4
    assert int(((d[inner] - math.sqrt(2)).abs() < 1e-12).sum()) == 4


@pytest.mark.parametrize("rows,cols", [(0, 3), (3, 0), (-1, 2), (2.5, 2)])
def test_zero_size_lattice_is_rejected(rows, cols):
    with pytest.raises(ValueError, match="lattice (rows|cols)=.*invalid"):
        Lattice(rows, cols)


def test_unknown_lattice_kind_is_rejected():
    with pytest.raises(ValueError, match="lattice kind='square'"):
        Lattice(2, 2, "square")
