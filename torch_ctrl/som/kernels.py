"""Neighbourhood kernels ``h_ci(k)`` (thesis eqs. 4.5 and 4.6) as functions of the squared lattice
distance ``||r_c - r_i||^2``, the learning rate ``alpha(k)`` and the width (``epsilon(k)`` for the
bubble, ``sigma(k)`` for the Gaussian)."""

from __future__ import annotations

from collections.abc import Callable

import torch

Kernel = Callable[[torch.Tensor, float, float], torch.Tensor]


def bubble(dist2: torch.Tensor, alpha: float, width: float) -> torch.Tensor:
    """Eq. 4.5: ``alpha`` where ``||r_c - r_i|| < epsilon``, 0 elsewhere."""
    return (dist2 < width * width).to(dist2.dtype) * alpha


def gaussian(dist2: torch.Tensor, alpha: float, width: float) -> torch.Tensor:
    """Eq. 4.6: ``alpha exp(-||r_c - r_i||^2 / (2 sigma^2))``."""
    return torch.exp(dist2 * (-0.5 / (width * width))) * alpha


KERNELS: dict[str, Kernel] = {"bubble": bubble, "gaussian": gaussian}


def get(name: str) -> Kernel:
    """The kernel called ``name``; ``ValueError`` naming the choices otherwise."""
    if name not in KERNELS:
        raise ValueError(f"kernel={name!r} is invalid: must be one of {list(KERNELS)}")
    return KERNELS[name]
