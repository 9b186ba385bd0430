"""Dynamic clustering: a self-organising map places the centres of an NRBF value function over the
states the learner visits (end of thesis section 4.3; ``approximator=nrbf_som``).

``SOMPlacement`` is a per-learner trial-end hook of the trainer, ``fn(trainer, ended)``: when
learner ``i`` has finished a multiple of ``every`` trials, it takes the states that learner
visited since its last placement (``trainer.trajectory``, kept when the trainer records it, and
trimmed to what placement still needs), fits
that learner's map to them starting from its current centres (the map's nodes *are* the
centres, node ``i`` = basis ``i``), moves the centres there with ``ScatteredNRBF.place`` (which
re-fits the weights to keep the value function) and zeroes the learner's eligibility traces,
which belong to the old centres. Placing at each learner's own trial end keeps the population
contract (docs/architecture.md#population-contract) when trials end at different times.

The map works in a box-normalised space: a non-periodic dimension ``x`` becomes
``(x - low) / (high - low)``, an angle ``theta`` the point ``(cos phi, sin phi) / (2 pi)`` on a
circle of circumference 1 (``phi = 2 pi (theta - low) / period``), so that states either side of
the wrap are neighbours for the map as they are for the network; a node's angle is
``atan2`` of its two coordinates. ``floor`` mixes in copies of the initial lattice (a uniform
cover of the box) as a share of the samples, so some centres stay where the learner has not been.
"""

from __future__ import annotations

import math

import torch
from omegaconf import DictConfig

from torch_ctrl.approximators.scattered_nrbf import WIDTH_RULES, ScatteredNRBF
from torch_ctrl.config import (require_bool, require_choice, require_int, require_nonnegative,
                               require_number, require_number_or_list, require_positive,
                               require_positive_int)
from torch_ctrl.som.settings import SOMSettings, fit
from torch_ctrl.som.settings import validate as validate_som


def embed(value: ScatteredNRBF, x: torch.Tensor) -> torch.Tensor:
    """States ``(..., 2)`` in the map's box-normalised space ``(..., 2 + #periodic)``."""
    cols = []
    for j, per in enumerate(value.periodic):
        z = (x[..., j] - value.low[j]) / (value.high[j] - value.low[j])
        if per:
            cols += [torch.cos(2 * math.pi * z) / (2 * math.pi),
                     torch.sin(2 * math.pi * z) / (2 * math.pi)]
        else:
            cols.append(z)
    return torch.stack(cols, dim=-1)


def unembed(value: ScatteredNRBF, z: torch.Tensor) -> torch.Tensor:
    """Inverse of ``embed`` (angles by ``atan2``, so points inside the circle map to its angle)."""
    cols, c = [], 0
    for j, per in enumerate(value.periodic):
        span = value.high[j] - value.low[j]
        if per:
            phi = torch.atan2(z[..., c + 1], z[..., c])
            cols.append(torch.remainder(phi / (2 * math.pi), 1.0) * span + value.low[j])
            c += 2
        else:
            cols.append(z[..., c] * span + value.low[j])
            c += 1
    return torch.stack(cols, dim=-1)


class SOMPlacement:
    """Place learner ``i``'s NRBF centres with a map fitted to its visited states.

    Args:
        settings: the map's training (``torch_ctrl.som.SOMSettings``); the lattice is the
            network's ``rows x cols``.
        every: trials between placements (none after the last trial: nothing would use it).
        max_samples: at most this many visited states per learner and placement (evenly
            subsampled); they are also the re-fit points of ``ScatteredNRBF.place``.
        floor: share of the map's samples that are copies of the initial lattice, in ``[0, 1)``.
        warm_start: start the map from the current centres (otherwise from ``settings.init``).
        seed: learner ``i``'s map uses seed ``seed + i`` (random init, online order).
    """

    def __init__(self, settings: SOMSettings, every: int = 1, max_samples: int = 500,
                 floor: float = 0.0, warm_start: bool = True, seed: int = 0) -> None:
        if every < 1 or max_samples < 1 or not 0 <= floor < 1:
            raise ValueError(f"need every >= 1, max_samples >= 1 and 0 <= floor < 1; got "
                             f"every={every}, max_samples={max_samples}, floor={floor}")
        self.settings, self.every, self.max_samples = settings, every, max_samples
        self.floor, self.warm_start, self.seed = floor, warm_start, seed
        self._start: list[int] | None = None      # per learner: first unread trajectory step
        self._chunks: list[list[torch.Tensor]] = []
        self.history: list[dict] = []

    def trajectory_needed_from(self, trainer) -> int | None:
        """The first trajectory step a learner that still places (not finished, not frozen) has
        not read; ``None`` (trim nothing) once none does, so the last trials stay readable."""
        if self._start is None:
            return 0
        running = [s for i, s in enumerate(self._start) if int(trainer.completed[i]) <
                   trainer.trials and not bool(trainer.frozen[i])]
        return min(running, default=None)

    def state_dict(self) -> dict:
        """Read positions, the states kept since each learner's last placement, the records."""
        return {"start": self._start, "chunks": [list(c) for c in self._chunks],
                "history": list(self.history)}

    def load_state_dict(self, state: dict) -> None:
        self._start = None if state["start"] is None else list(state["start"])
        self._chunks = [list(c) for c in state["chunks"]]
        self.history = list(state["history"])

    def __call__(self, trainer, ended: torch.Tensor) -> None:
        """Per-learner hook: the learners in ``ended (P,)`` have just finished a trial."""
        now = len(trainer.trajectory)
        if self._start is None:
            self._start = [0] * trainer.P
            self._chunks = [[] for _ in range(trainer.P)]
        for i in ended.nonzero().flatten().tolist():
            # a learner that sat finished while the others ran (a resumed run with more trials)
            # reads from what is kept
            steps = trainer.trajectory[max(self._start[i], trainer.trajectory.base):now]
            self._start[i] = now
            if steps:
                self._chunks[i].append(torch.stack([x[i] for x, _ in steps]))
            k = int(trainer.completed[i])
            if k % self.every or k >= trainer.trials or not self._chunks[i]:
                continue
            states = torch.cat(self._chunks[i])
            self._chunks[i] = []
            record = self.place(trainer.learner.value, [states], learners=[i])
            for e in trainer.learner.traces:
                e[i] = 0
            self.history.append({"learner": i, "trial": k, **record})

    def place(self, value: ScatteredNRBF, states, learners: list[int] | None = None) -> dict:
        """Fit learner ``learners[j]``'s map to ``states[j] (N_j, 2)`` and move its centres to the
        map's nodes (all learners, with ``states (P, N, 2)``, by default).

        Returns the mean over the placed learners of the number of samples, the distance the
        centres moved (in initial spacings), the RMS change of ``V`` on the re-fit points and the
        quantization error (eq. 4.7, box-normalised units)."""
        if not isinstance(value, ScatteredNRBF):
            raise TypeError(f"SOMPlacement needs a ScatteredNRBF value function, got "
                            f"{type(value).__name__}")
        learners = list(range(value.population)) if learners is None else learners
        records = [self._place_one(value, i, s) for i, s in zip(learners, states)]
        return {key: sum(r[key] for r in records) / len(records) for key in records[0]}

    def _place_one(self, value: ScatteredNRBF, i: int, states: torch.Tensor) -> dict:
        stride = max(1, -(-states.shape[0] // self.max_samples))
        states = states[::stride].detach().to(value.centres)
        data = embed(value, states)[None]
        if self.floor > 0:
            copies = math.ceil(self.floor / (1 - self.floor) * data.shape[1] / value.num_basis)
            cover = embed(value, value.lattice_points()).repeat(copies, 1)
            data = torch.cat([data, cover[None]], dim=1)
        initial = embed(value, value.centres[i:i + 1]) if self.warm_start else None
        som = fit(data, value.rows, value.cols, self.settings, self.seed + i, 1, initial=initial)
        centres = value.centres.clone()
        centres[i] = unembed(value, som.weights)[0]
        old = value.centres[i].clone()
        mask = torch.zeros(value.population, dtype=torch.bool, device=centres.device)
        mask[i] = True
        refit = value.place(centres, states[None].expand(value.population, -1, -1), mask=mask)
        return {"samples": states.shape[0],
                "moved": float(value.distance(value.centres[i], old).mean()),
                "refit_rms": float(refit[i]),
                "quantization_error": float(som.quantization_error(data).mean())}


def validate(cfg: DictConfig, key: str = "approximator") -> SOMSettings:
    """Checks of an ``nrbf_som`` group at ``key`` (the network's keys and ``placement``); returns
    the map's settings. Each failure names its key."""
    for name in ("rows", "cols"):
        require_int(cfg, f"{key}.{name}", ge=2)
    require_number_or_list(cfg, f"{key}.width", length=2, gt=0)
    require_choice(cfg, f"{key}.width_rule", WIDTH_RULES)
    require_nonnegative(cfg, f"{key}.init_scale")
    require_positive(cfg, f"{key}.ridge")
    p = f"{key}.placement"
    require_positive_int(cfg, f"{p}.every")
    require_positive_int(cfg, f"{p}.max_samples")
    require_number(cfg, f"{p}.floor", ge=0, lt=1)
    require_bool(cfg, f"{p}.warm_start")
    return validate_som(cfg, f"{p}.som")
