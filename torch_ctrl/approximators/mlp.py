"""Multi-layer perceptron with tanh hidden layers (thesis appendix C), batched over learners.

Each learner has its own weights: layer ``k`` holds ``W_k`` of shape ``(P, fan_in, fan_out)`` and
``b_k`` of shape ``(P, fan_out)``, applied with one batched matrix product for the population.
Inputs are encoded before the first layer: a periodic dimension ``theta`` becomes
``(cos theta, sin theta)`` (continuous across the wrap), any other dimension is scaled from
``[low, high]`` to ``[-1, 1]``.

With ``skip=True`` a linear map of the encoded input is added to the output,
``y = s (tanh-layers(h) + h W_skip)``: a function linear in ``(cos theta, sin theta, omega, u)``,
such as the pendulum's dynamics (eq. 5.2), is then in reach of the linear part alone, and the
hidden layers learn only the rest. ``W_skip`` starts at zero, so the initial function is the
MLP's own.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import nn

from torch_ctrl.approximators.base import Approximator, as_per_dim, uniform_per_learner_


class MLP(Approximator):
    """``(P, B, in_dim) -> (P, B, out_dim)`` through tanh hidden layers of widths ``hidden``.

    Args:
        population: number of independent learners ``P``.
        low, high: per-dimension input range used for scaling (and the period of periodic
            dimensions, which must be ``2 pi``).
        out_dim: number of outputs.
        hidden: widths of the tanh hidden layers.
        periodic: per dimension, whether it is an angle (encoded as cos/sin).
        output_init: ``"zero"`` starts the output layer at zero (the network outputs 0, like the
            thesis's zero-initialised value NRBF) or ``"uniform"`` like the hidden layers.
        output_scale: the network's output is multiplied by this (the range of the target).
        skip: add a linear map of the encoded input to the output (starts at zero).
    """

    def __init__(self, population: int, low: Sequence[float], high: Sequence[float],
                 out_dim: int = 1, hidden: Sequence[int] = (64, 64),
                 periodic: Sequence[bool] | None = None, output_init: str = "zero",
                 output_scale: float = 1.0, skip: bool = False) -> None:
        super().__init__()
        n = len(low)
        self.population, self.in_dim, self.out_dim = population, n, out_dim
        self.periodic = tuple(bool(p) for p in (periodic or [False] * n))
        if output_init not in ("zero", "uniform"):
            raise ValueError(f"output_init must be 'zero' or 'uniform', got {output_init!r}")
        if not isinstance(skip, bool):
            raise TypeError(f"skip must be true or false, got {skip!r}")
        if any(int(h) < 1 for h in hidden):
            raise ValueError(f"hidden widths must be >= 1, got {list(hidden)}")
        self.output_init, self.output_scale = output_init, float(output_scale)
        lo = torch.tensor(as_per_dim(low, n, "low"), dtype=torch.float64)
        hi = torch.tensor(as_per_dim(high, n, "high"), dtype=torch.float64)
        self.register_buffer("centre", (hi + lo) / 2)
        self.register_buffer("half_range", (hi - lo) / 2)
        widths = [n + sum(self.periodic), *[int(h) for h in hidden], out_dim]
        self.weights = nn.ParameterList(
            nn.Parameter(torch.zeros(population, a, b, dtype=torch.float64))
            for a, b in itertools.pairwise(widths))
        self.biases = nn.ParameterList(
            nn.Parameter(torch.zeros(population, b, dtype=torch.float64)) for b in widths[1:])
        self.skip = (nn.Parameter(torch.zeros(population, widths[0], out_dim,
                                              dtype=torch.float64)) if skip else None)

    def reset_parameters(self, generators: Sequence[torch.Generator]) -> None:
        """Uniform in ``[-1/sqrt(fan_in), 1/sqrt(fan_in)]`` per learner (PyTorch's default);
        the skip map, if any, at zero."""
        with torch.no_grad():
            last = len(self.weights) - 1
            for k, (w, b) in enumerate(zip(self.weights, self.biases)):
                bound = 1.0 / math.sqrt(w.shape[1])
                uniform_per_learner_(w, generators, bound)
                uniform_per_learner_(b, generators, bound)
                if k == last and self.output_init == "zero":
                    w.zero_()
                    b.zero_()
            if self.skip is not None:
                self.skip.zero_()

    def encode(self, x: torch.Tensor) -> torch.Tensor:
        """cos/sin for periodic dimensions, ``[low, high] -> [-1, 1]`` for the others."""
        parts = []
        for j, per in enumerate(self.periodic):
            if per:
                parts += [torch.cos(x[..., j]), torch.sin(x[..., j])]
            else:
                parts.append((x[..., j] - self.centre[j]) / self.half_range[j])
        return torch.stack(parts, dim=-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        self.check_input(x)
        h = z = self.encode(x)
        last = len(self.weights) - 1
        for k, (w, b) in enumerate(zip(self.weights, self.biases)):
            h = torch.baddbmm(b[:, None, :], h, w)
            if k < last:
                h = torch.tanh(h)
        if self.skip is not None:
            h = h + torch.bmm(z, self.skip)
        return h * self.output_scale
