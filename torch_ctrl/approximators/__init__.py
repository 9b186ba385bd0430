"""Function approximators (``nn.Module``s) behind one interface: see ``base.Approximator``."""

from torch_ctrl.approximators.base import Approximator
from torch_ctrl.approximators.mlp import MLP
from torch_ctrl.approximators.nrbf import NRBF

__all__ = ["Approximator", "MLP", "NRBF"]
