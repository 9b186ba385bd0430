"""Checks on the data a map is trained on or evaluated with: one place for the clear errors on an
empty set, NaN rows, a wrong dimension or a wrong population size."""

from __future__ import annotations

import torch


def check_data(data: torch.Tensor, population: int, dim: int | None = None) -> torch.Tensor:
    """Return ``data`` as a ``(P, N, n)`` float tensor (a shared ``(N, n)`` set is expanded to every
    learner without a copy).

    Raises ``ValueError`` naming the problem: not a 2-D/3-D tensor, an empty set, non-finite rows
    (their indices are given), ``n != dim``, or a leading dimension other than ``population``.
    """
    if not isinstance(data, torch.Tensor):
        raise ValueError(f"data must be a torch.Tensor of shape (N, n) or (P, N, n), "
                         f"got {type(data).__name__}")
    if data.dim() not in (2, 3):
        raise ValueError(f"data must have shape (N, n) or (P, N, n), got shape {tuple(data.shape)}")
    if data.shape[-2] == 0 or data.shape[-1] == 0:
        raise ValueError(f"data is empty (shape {tuple(data.shape)}): a map needs at least one "
                         "sample of dimension >= 1")
    if dim is not None and data.shape[-1] != dim:
        raise ValueError(f"data has dimension n={data.shape[-1]} but the map's reference vectors "
                         f"have dimension {dim}")
    if data.dim() == 3 and data.shape[0] != population:
        raise ValueError(f"data has {data.shape[0]} learner sets but the population is "
                         f"{population}")
    if not data.is_floating_point():
        data = data.to(torch.get_default_dtype())
    bad = ~torch.isfinite(data).all(-1)
    if bad.any():
        rows = torch.nonzero(bad)[:, -1].unique()
        shown = rows[:5].tolist()
        raise ValueError(f"data has {rows.numel()} row(s) with NaN or infinite values "
                         f"(rows {shown}{' ...' if rows.numel() > 5 else ''})")
    return data.expand(population, *data.shape[-2:])
