"""Exploration by low-pass filtered Gaussian noise (thesis section 3.4, eq. 3.37-3.38).

The filter ``tau_n dn/dt = -n + N(t)`` is discretised in one of two ways, with one standard
normal draw ``N`` per learner step:

- ``discretisation="euler"`` (the thesis, literally): ``n <- n + (dt/tau_n)(-n + N)``. Its
  stationary standard deviation is ``sqrt(dt / (2 tau_n - dt))`` (0.142 for ``dt = 0.02``,
  ``tau_n = 0.5``): the noise level depends on ``dt``.
- ``discretisation="unit"``: the exact Ornstein-Uhlenbeck step scaled to unit stationary variance,
  ``n <- a n + sqrt(1 - a^2) N`` with ``a = exp(-dt/tau_n)``: the same correlation time, a noise
  level of 1 whatever ``dt``, so that ``sigma_0`` is the noise amplitude itself.

The amplitude is scaled by the value (eq. 3.38): ``sigma = sigma_0 clip((V_1 - V) / (V_1 - V_0),
0, 1)``, full exploration in poor states and none in good ones. ``schedule="linear_decay"``
(section 7.3) multiplies ``sigma`` by ``1 - k / (trials - 1)`` in trial ``k`` (0-based),
reaching zero at the last trial; ``schedule="time_decay"``, its form for a time-based run such as
the docking (whose trials do not end on a schedule), by ``max(0, 1 - t / decay_time)`` at the
run's time ``t`` (steps taken times ``dt``).

Each learner's normal draws come from its own generator, pre-drawn one block of
``steps_per_trial`` at a time (a new block at each trial start, and when a long trial, such as a
docking trial that goes on after success, has used its block), so a learner sees the same noise
whatever population it runs in (docs/architecture.md#population-contract).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

SCHEDULES = ("value", "linear_decay", "time_decay")


class FilteredNoise:
    """Per-learner filtered noise ``n(t)`` of dimension ``action_dim`` with value-scaled
    ``sigma``."""

    def __init__(self, population: int, action_dim: int, dt: float, tau_n: float,
                 sigma_0: float, v0: float, v1: float, steps_per_trial: int,
                 generators: Sequence[torch.Generator], dtype: torch.dtype,
                 device: torch.device | str = "cpu", schedule: str = "value",
                 trials: int = 1, discretisation: str = "euler",
                 decay_time: float | None = None) -> None:
        if discretisation not in ("euler", "unit"):
            raise ValueError(f"discretisation must be 'euler' or 'unit', got {discretisation!r}")
        if schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got {schedule!r}")
        if schedule == "time_decay" and not (decay_time is not None and decay_time > 0):
            raise ValueError(f"schedule='time_decay' needs a decay_time > 0, got {decay_time}")
        self.dt, self.tau_n, self.sigma_0, self.v0, self.v1 = dt, tau_n, sigma_0, v0, v1
        self.schedule, self.trials, self.decay_time = schedule, trials, decay_time
        if discretisation == "euler":
            self.keep, self.gain = 1 - dt / tau_n, dt / tau_n
        else:
            self.keep = math.exp(-dt / tau_n)
            self.gain = math.sqrt(1 - self.keep ** 2)
        self.generators = generators
        self.steps_per_trial = steps_per_trial
        self.n = torch.zeros(population, action_dim, dtype=dtype, device=device)
        self.draws = torch.zeros(population, steps_per_trial, action_dim, dtype=dtype,
                                 device=device)
        self.cursor = torch.zeros(population, dtype=torch.long, device=device)
        self.steps = torch.zeros((), dtype=torch.long, device=device)   # filter steps taken
        self._left = steps_per_trial     # steps before some learner's block may run out (host)
        self.reset(torch.ones(population, dtype=torch.bool, device=device))

    def _draw(self, mask: torch.Tensor) -> None:
        for i in mask.nonzero().flatten().tolist():
            self.draws[i] = torch.randn(self.draws.shape[1:], generator=self.generators[i],
                                        dtype=torch.float64).to(self.draws.dtype)
        self.cursor[mask] = 0

    def reset(self, mask: torch.Tensor) -> None:
        """New trial for learners in ``mask``: ``n = 0`` and a fresh block of normal draws."""
        self._draw(mask)
        self.n[mask] = 0

    def sigma(self, value: torch.Tensor, trial: torch.Tensor) -> torch.Tensor:
        """Exploration amplitude (eq. 3.38), times the schedule: ``(P,)``."""
        s = self.sigma_0 * ((self.v1 - value) / (self.v1 - self.v0)).clamp(0, 1)
        if self.schedule == "linear_decay":
            s = s * (1 - trial.to(s.dtype) / max(self.trials - 1, 1)).clamp(min=0)
        elif self.schedule == "time_decay":
            s = s * (1 - self.steps.to(s.dtype) * (self.dt / self.decay_time)).clamp(min=0)
        return s

    def advance(self, active: torch.Tensor | None = None) -> torch.Tensor:
        """One step of the filter (eq. 3.37) for the learners in ``active`` (default: all; the
        others keep their noise): ``refill`` then ``step``; returns ``n``: ``(P, action_dim)``."""
        self.refill()
        return self.step(active)

    def refill(self) -> None:
        """The host's part of a filter step: new blocks of draws for the learners whose block is
        used up, where a Python count of the steps left says that one may be (the device is
        looked at only then)."""
        if self._left <= 0:
            self._draw(self.cursor >= self.steps_per_trial)
            self._left = self.steps_per_trial - int(self.cursor.max())
        self._left -= 1

    def step(self, active: torch.Tensor | None = None) -> torch.Tensor:
        """The tensor part of a filter step (eq. 3.37), after ``refill``: no host logic, so that
        a compiled step takes it inside its graph; returns ``n``: ``(P, action_dim)``."""
        self.steps = self.steps + 1
        idx = self.cursor.clamp(max=self.steps_per_trial - 1)
        big_n = self.draws[torch.arange(len(idx), device=idx.device), idx]
        new = self.keep * self.n + self.gain * big_n
        if active is None:
            self.n, self.cursor = new, self.cursor + 1
        else:
            self.n = torch.where(active[:, None], new, self.n)
            self.cursor = self.cursor + active.long()
        return self.n

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {"n": self.n.clone(), "draws": self.draws.clone(), "cursor": self.cursor.clone(),
                "left": self._left, "steps": self.steps.clone()}

    def load_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        self.n, self.draws = state["n"].clone(), state["draws"].clone()
        self.cursor = state["cursor"].clone()
        self._left = state.get("left", self.steps_per_trial - int(self.cursor.max()))
        self.steps = state.get("steps", torch.zeros((), dtype=torch.long)).to(self.n.device)
