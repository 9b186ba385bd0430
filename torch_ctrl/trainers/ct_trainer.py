"""Trial loop of the continuous-time learner (thesis Algorithm 3.1) for a population.

The trainer wires already-built parts: a trial environment (auto-resetting, e.g.
``PendulumTrials``), a ``ValueLearner``, a ``ValueGradientPolicy`` with its dynamics model, and
``FilteredNoise``. Per step and for all ``P`` learners at once it

1. evaluates ``V`` at ``x(t - dt)`` and ``x(t)`` with their gradients (autograd),
2. updates the value weights with the TD error (eq. 3.27-3.31) and, if the model learns, the model
   (eq. 3.35-3.36),
3. acts with the value-gradient policy and filtered exploration (eq. 3.20, 3.37-3.38),
4. steps the plant; learners whose trial ended are reset on their own.

Behaviour that differs between runs (logging, checkpoints, progress, monitoring) attaches as
callbacks, not as ``if``s here: ``callbacks`` ``fn(trainer, k)`` run when every learner has
finished trial ``k`` (population summaries); ``learner_callbacks`` ``fn(trainer, ended)`` run
when the learners in the mask ``ended`` have just finished a trial, at each learner's own time
(what changes a learner, such as SOM placement, goes here to keep DESIGN 2.1's contract).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import torch

from torch_ctrl.ct.exploration import FilteredNoise
from torch_ctrl.ct.policy import ValueGradientPolicy
from torch_ctrl.ct.value import ValueLearner
from torch_ctrl.errors import DivergenceError

METRICS = ("t_up", "duration", "success", "return", "td_rms", "value_mean", "model_rms")


@dataclass
class History:
    """Per-learner, per-trial results: each entry is a ``(P, trials)`` tensor (NaN: not run)."""

    population: int
    trials: int
    data: dict[str, torch.Tensor] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in METRICS:
            self.data.setdefault(name, torch.full((self.population, self.trials), float("nan"),
                                                  dtype=torch.float64))

    def __getitem__(self, name: str) -> torch.Tensor:
        return self.data[name]


TrialCallback = Callable[["CTTrainer", int], None]
LearnerCallback = Callable[["CTTrainer", torch.Tensor], None]


class CTTrainer:
    """Runs ``trials`` trials per learner (Algorithm 3.1).

    Args:
        env: population trial environment with ``x``, ``step(u)``, ``reset(mask)``, ``spec.dt``.
        learner: value learner.
        policy: value-gradient policy (its ``model`` may learn: ``model.learns``).
        noise: exploration noise, or ``None`` for greedy actions.
        trials: trials per learner.
        learn: update value and model weights (``False`` for test trials, figure 5.4).
        early_stop: stop once every learner has had a successful trial.
        callbacks: ``fn(trainer, k)`` called when all learners have finished trial ``k``
            (0-based).
        learner_callbacks: ``fn(trainer, ended)`` called when the learners in ``ended (P,)``
            have just finished a trial (``trainer.completed`` already counts it).
    """

    def __init__(self, env, learner: ValueLearner, policy: ValueGradientPolicy,
                 noise: FilteredNoise | None, trials: int, learn: bool = True,
                 early_stop: bool = False, callbacks: list[TrialCallback] | None = None,
                 record_trajectory: bool = False,
                 learner_callbacks: list[LearnerCallback] | None = None) -> None:
        self.env, self.learner, self.policy, self.noise = env, learner, policy, noise
        self.model = policy.model
        self.trials, self.learn, self.early_stop = trials, learn, early_stop
        self.callbacks = list(callbacks or [])
        self.learner_callbacks = list(learner_callbacks or [])
        self.P = env.P
        self.history = History(self.P, trials)
        self.completed = torch.zeros(self.P, dtype=torch.long)
        self.reported = 0
        self.global_step = 0
        self.learner_steps = 0
        self.wall_s = 0.0
        self._run_start: float | None = None
        self.record_trajectory = record_trajectory
        self.trajectory: list[tuple[torch.Tensor, torch.Tensor]] = []
        dtype, device = env.x.dtype, env.x.device
        self._acc = {k: torch.zeros(self.P, dtype=dtype, device=device)
                     for k in ("td_sq", "value", "model_sq", "n")}
        self.x_prev = env.x.clone()
        self.u_prev = torch.zeros(self.P, self.model.action_dim, dtype=dtype,
                                  device=device)
        self.has_prev = torch.zeros(self.P, dtype=torch.bool, device=device)
        self._reward = torch.zeros(self.P, dtype=dtype, device=device)

    @property
    def active(self) -> torch.Tensor:
        return self.completed < self.trials

    @property
    def done(self) -> bool:
        if self.early_stop and bool((self.history["success"] == 1).any(1).all()):
            return True
        return not bool(self.active.any())

    @property
    def elapsed(self) -> float:
        """Seconds spent in ``run`` so far, over all runs of this (possibly resumed) trainer."""
        running = time.perf_counter() - self._run_start if self._run_start is not None else 0.0
        return self.wall_s + running

    def run(self) -> History:
        """Step until every learner has run its trials (or early stop); returns the history."""
        self._run_start = time.perf_counter()
        try:
            while not self.done:
                self.step()
        finally:
            self.wall_s, self._run_start = self.elapsed, None
        return self.history

    def step(self) -> None:
        env, learner = self.env, self.learner
        x = env.x
        active = self.active.to(x.device)
        est = learner.evaluate(self.x_prev, x)
        update = self.has_prev & active
        if self.learn:
            delta = learner.td_error(self._reward, est)
            self._check_finite(delta, est.value, update)
            learner.update(delta, est, update)
            self._acc["td_sq"] += torch.where(update, delta ** 2, 0)
            if self.model.learns:
                err = self.model.update(self.x_prev, self.u_prev, x, env.spec.dt, update)
                self._check_finite(err, est.value, update, what="model error")
                self._acc["model_sq"] += torch.where(update, err, 0)
        self._acc["value"] += torch.where(active, est.value, 0)
        self._acc["n"] += active.to(est.value.dtype)
        noise = None
        if self.noise is not None:
            n = self.noise.advance(active)
            trial = self.completed.to(x.device)
            noise = self.noise.sigma(est.value, trial)[:, None] * n
        u = self.policy.act(x, est.grad_x, noise)
        if self.record_trajectory:
            self.trajectory.append((x.detach().clone(), u.detach().clone()))
        self.x_prev, self.u_prev = x.detach().clone(), u.detach()
        self._reward, ended, record = env.step(u, active)     # finished learners stay frozen
        self.global_step += 1
        self.learner_steps += int(active.sum())
        self.has_prev = torch.where(active, ~ended, self.has_prev)
        if bool(ended.any()):
            learner.reset_traces(ended)             # the next trial starts clean (Alg. 3.1) ...
            if self.noise is not None:
                self.noise.reset(ended)
            self.x_prev = torch.where(ended[:, None], env.x, self.x_prev)
            self._end_trials(ended & active, record)   # ... before callbacks may checkpoint

    def _check_finite(self, delta: torch.Tensor, value: torch.Tensor, mask: torch.Tensor,
                      what: str = "TD error") -> None:
        bad = mask & ~(torch.isfinite(delta) & torch.isfinite(value))
        if bool(bad.any()):
            i = int(bad.nonzero()[0])
            raise DivergenceError(
                f"learner {i} diverged in trial {int(self.completed[i]) + 1} at step "
                f"{int(self.env.steps[i])} (global step {self.global_step}): {what}="
                f"{float(delta[i]):.4g}, V={float(value[i]):.4g}; the last checkpoint on disk "
                f"is the last good state")

    def _end_trials(self, ended: torch.Tensor, record: dict[str, torch.Tensor]) -> None:
        acc = self._acc
        n = acc["n"].clamp(min=1)
        values = {"t_up": record["t_up"], "duration": record["duration"],
                  "success": record["success"].to(n.dtype), "return": record["return"],
                  "td_rms": (acc["td_sq"] / n).sqrt(), "value_mean": acc["value"] / n,
                  "model_rms": (acc["model_sq"] / n).sqrt()}
        for i in ended.nonzero().flatten().tolist():
            k = int(self.completed[i])
            for name, v in values.items():
                self.history[name][i, k] = float(v[i])
            self.completed[i] += 1
        for a in acc.values():
            a[ended] = 0
        for cb in self.learner_callbacks:
            cb(self, ended)
        while self.reported < min(int(self.completed.min()), self.trials):
            k = self.reported
            self.reported += 1                      # a checkpoint taken in a callback is complete
            for cb in self.callbacks:
                cb(self, k)

    def state_dict(self) -> dict:
        """Everything needed to continue this run exactly (checkpoints)."""
        return {"value": self.learner.value.state_dict(), "learner": self.learner.state_dict(),
                "model": self.model.state_dict() if self.model.learns else None,
                "env": self.env.state_dict(),
                "noise": self.noise.state_dict() if self.noise is not None else None,
                "history": self.history.data, "completed": self.completed,
                "reported": self.reported, "global_step": self.global_step,
                "learner_steps": self.learner_steps, "wall_s": self.wall_s, "acc": self._acc,
                "x_prev": self.x_prev,
                "u_prev": self.u_prev, "has_prev": self.has_prev,
                "reward": self._reward}

    def load_state_dict(self, state: dict) -> None:
        device = self.env.x.device
        to = lambda t: t.to(device) if isinstance(t, torch.Tensor) else t  # noqa: E731
        self.learner.value.load_state_dict(state["value"])
        self.learner.load_state_dict(state["learner"])
        if self.model.learns:
            self.model.load_state_dict(state["model"])
        self.env.load_state_dict(state["env"])
        if self.noise is not None:
            self.noise.load_state_dict({k: to(v) for k, v in state["noise"].items()})
        for name, saved in state["history"].items():     # a resumed run may run more trials
            k = min(saved.shape[1], self.trials)
            self.history[name][:, :k] = saved[:, :k]
        for key in ("completed", "reported", "global_step", "learner_steps", "wall_s"):
            setattr(self, key, state[key])
        for key in ("x_prev", "u_prev", "has_prev"):
            setattr(self, key, to(state[key]))
        self._acc = {k: to(v) for k, v in state["acc"].items()}
        self._reward = to(state["reward"])
