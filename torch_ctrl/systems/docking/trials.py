"""Per-learner statistics of an interval (a trial, a 400 s window): the trial metrics of
docs/docking.md.

Sampled at every plant step from the true port-to-port error ``e_real`` (both lateral axes), its
rate, and the applied lateral forces: RMS and max of ``e_p2p`` and of its rate, and the fuel
``integral of |F_y| + |F_z| dt`` (N s), reported per 400 s.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

METRICS = ("duration", "rms_e_p2p", "max_e_p2p", "rms_e_p2p_rate", "max_e_p2p_rate",
           "fuel_per_400s")


class Sample(NamedTuple):
    """One plant step's contribution to an interval's sums (``IntervalStats.sample``)."""

    samples: int             # error samples per learner (axes)
    dt: float
    sum_e2: torch.Tensor     # (P,) each
    sum_ed2: torch.Tensor
    max_e: torch.Tensor
    max_ed: torch.Tensor
    fuel: torch.Tensor


class IntervalStats:
    """Running sums for P learners: ``add`` each plant step, ``values``/``clear`` per interval."""

    def __init__(self, population: int, dtype: torch.dtype, device: torch.device) -> None:
        z = torch.zeros(population, dtype=dtype, device=device)
        self.time, self.sum_e2, self.max_e = z.clone(), z.clone(), z.clone()
        self.sum_ed2, self.max_ed, self.fuel = z.clone(), z.clone(), z.clone()
        self.samples = z.clone()

    @staticmethod
    def sample(e: torch.Tensor, e_d: torch.Tensor, force: torch.Tensor, dt: float) -> Sample:
        """What one plant step adds, from ``e``, ``e_d``, ``force`` each (P, k): computed once
        for all the intervals that take the same step."""
        return Sample(e.shape[1], dt, (e * e).sum(1), (e_d * e_d).sum(1), e.abs().amax(1),
                      e_d.abs().amax(1), force.abs().sum(1) * dt)

    def add(self, e: torch.Tensor, e_d: torch.Tensor, force: torch.Tensor, dt: float) -> None:
        """One plant step: ``e``, ``e_d``, ``force`` each (P, k)."""
        self.add_sample(self.sample(e, e_d, force, dt))

    def add_sample(self, s: Sample) -> None:
        """One plant step's ``sample``."""
        self.samples += s.samples
        self.time += s.dt
        self.sum_e2 += s.sum_e2
        self.sum_ed2 += s.sum_ed2
        torch.maximum(self.max_e, s.max_e, out=self.max_e)
        torch.maximum(self.max_ed, s.max_ed, out=self.max_ed)
        self.fuel += s.fuel

    def values(self) -> dict[str, torch.Tensor]:
        """The metrics (each (P,)) of the interval so far; NaN where it has no sample yet
        (the duration is then 0)."""
        empty = self.samples == 0
        n = self.samples.clamp_min(1)
        nan = lambda v: torch.where(empty, float("nan"), v)  # noqa: E731
        return {"duration": self.time, "rms_e_p2p": nan((self.sum_e2 / n).sqrt()),
                "max_e_p2p": nan(self.max_e), "rms_e_p2p_rate": nan((self.sum_ed2 / n).sqrt()),
                "max_e_p2p_rate": nan(self.max_ed),
                "fuel_per_400s": nan(self.fuel * 400.0 / self.time.clamp_min(1e-12))}

    def clear(self, mask: torch.Tensor) -> None:
        """Start a new interval for the learners in ``mask`` (P,)."""
        for t in (self.time, self.sum_e2, self.max_e, self.sum_ed2, self.max_ed, self.fuel,
                  self.samples):
            t.masked_fill_(mask, 0.0)
