import pytest
import torch

from torch_ctrl.som.lattice import Lattice
from torch_ctrl.som.map import SelfOrganisingMap
from torch_ctrl.som.settings import SOMSettings, fit


@pytest.fixture
def som() -> SelfOrganisingMap:
    return SelfOrganisingMap(Lattice(2, 2), torch.zeros(1, 4, 3))


def test_data_of_the_wrong_dimension(som):
    with pytest.raises(ValueError, match="dimension n=5 but the map's reference vectors have "
                                         "dimension 3"):
        som.quantization_error(torch.zeros(10, 5))


def test_nan_rows_are_named(som):
    data = torch.zeros(10, 3)
    data[4, 1] = float("nan")
    data[7, 0] = float("inf")
    with pytest.raises(ValueError, match=r"2 row\(s\) with NaN or infinite values \(rows \[4, 7\]"):
        som.winners(data)
    with pytest.raises(ValueError, match="NaN"):
        fit(data, 2, 2, SOMSettings())


@pytest.mark.parametrize("shape", [(0, 3), (5, 0)])
def test_empty_set(som, shape):
    with pytest.raises(ValueError, match="data is empty"):
        fit(torch.zeros(shape), 2, 2, SOMSettings())
    with pytest.raises(ValueError, match="data is empty"):
        som.topographic_error(torch.zeros(shape))


def test_zero_size_lattice():
    with pytest.raises(ValueError, match="lattice rows=0 is invalid"):
        fit(torch.zeros(5, 3), 0, 2, SOMSettings())


def test_wrong_population_and_shapes(som):
    with pytest.raises(ValueError, match="2 learner sets but the population is 1"):
        som.winners(torch.zeros(2, 5, 3))
    with pytest.raises(ValueError, match=r"shape \(N, n\) or \(P, N, n\)"):
        som.winners(torch.zeros(5))
    with pytest.raises(ValueError, match="weights must have shape"):
        SelfOrganisingMap(Lattice(2, 2), torch.zeros(1, 5, 3))
    with pytest.raises(ValueError, match="at least 2 nodes"):
        SelfOrganisingMap(Lattice(1, 1), torch.zeros(1, 1, 3)).topographic_error(torch.zeros(4, 3))
