"""Iteration loop of continuous fitted value iteration (``learner=fvi``; ``ct.fvi``).

Each iteration, for all ``P`` learners at once:

0. with a model fitted to data (``experience``, ``trainers.experience``), where due: a trial of
   every learner in the plant, into the replay buffer, and the model's fit;
1. sample states: ``sample(iteration) -> (P, N, n)`` (the region, near the goal, the greedy
   roll-outs; built by the experiment, each learner from its own generator);
2. freeze a copy ``V'`` of the value (``polyak = 1``: the value itself; ``< 1``: a running average
   ``V' <- polyak V + (1 - polyak) V'``);
3. the lambda-return target of every state under ``V'``'s greedy policy (``FittedValueIteration.
   target``), and the fit of ``V`` to it (``epochs`` passes of minibatches of ``batch``);
4. a learner whose target, loss or weights are not finite is put back at the weights it started
   the iteration with and frozen; the others go on (``on_divergence="stop"`` ends the run);
5. every ``test_every`` iterations (and after the last) the experiment's ``test(trainer)`` runs
   the greedy policy on the plant; its per-learner results go into ``history``.

Hooks: ``register("post_iteration", hook)``, ``hook(trainer, k)`` after iteration ``k`` (0-based)
and its test; a hook with ``state_dict`` / ``load_state_dict`` is saved in checkpoints under its
name. ``request_stop(reason)`` ends the run after the current iteration (SIGINT, SIGTERM).
Everything that decides the next iteration (value, frozen copy, optimizer, counters, history)
is in ``state_dict``; the generators are the experiment's to save, as for ``CTTrainer``.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable

import torch

from torch_ctrl.approximators import Approximator
from torch_ctrl.ct.fvi import FittedValueIteration
from torch_ctrl.trainers.ct_trainer import History
from torch_ctrl.trainers.experience import Experience

ITERATION_METRICS = ("fit_loss", "target_mean")
Hook = Callable[..., None]


class FVITrainer:
    """Runs a population through ``iterations`` of fitted value iteration.

    Args:
        objective: the target and the fit (``ct.fvi.FittedValueIteration``).
        value: the population's value approximator.
        optimizer: over ``value``'s parameters.
        sample: ``iteration -> (P, N, n)`` states of this iteration.
        generators: one per learner (the fit's minibatch order).
        iterations, epochs, batch, polyak: module docstring.
        test: ``trainer -> {metric: (P,) tensor}``, the greedy test, or ``None``.
        test_every: iterations between tests (0: only after the last).
        step_scale: ``(P,)`` learning rates, one per learner, with ``optimizer`` at ``lr = 1``
            (``FittedValueIteration.fit``), or ``None``.
        on_divergence: ``"freeze"`` or ``"stop"``.
        plant: the plant, kept for those who draw or test the learners.
        experience: the data step of a fitted model (``trainers.experience.Experience``), or
            ``None`` (a known model).
    """

    def __init__(self, objective: FittedValueIteration, value: Approximator,
                 optimizer: torch.optim.Optimizer, sample: Callable[[int], torch.Tensor],
                 generators: list[torch.Generator], iterations: int, epochs: int, batch: int,
                 polyak: float = 1.0, test: Callable[["FVITrainer"], dict] | None = None,
                 test_every: int = 1, on_divergence: str = "freeze", plant: object = None,
                 step_scale: torch.Tensor | None = None,
                 experience: Experience | None = None) -> None:
        if on_divergence not in ("freeze", "stop"):
            raise ValueError(f"on_divergence must be 'freeze' or 'stop', got {on_divergence!r}")
        if not 0.0 < polyak <= 1.0:
            raise ValueError(f"polyak must be in (0, 1], got {polyak}")
        self.objective, self.value, self.optimizer = objective, value, optimizer
        self.sample, self.generators, self.plant = sample, generators, plant
        self.iterations, self.epochs, self.batch, self.polyak = iterations, epochs, batch, polyak
        self.test, self.test_every, self.on_divergence = test, test_every, on_divergence
        self.step_scale, self.experience = step_scale, experience
        self.P = value.population
        self.frozen_value = copy.deepcopy(value).requires_grad_(False)
        self.history = History(self.P, iterations, ITERATION_METRICS)
        self.completed = 0                     # iterations done
        self.frozen = torch.zeros(self.P, dtype=torch.bool)
        self.diverged: list[dict] = []
        self.train_s, self.test_s = 0.0, 0.0      # sampling, targets, fits | greedy tests
        self.stop_reason: str | None = None
        self.hooks: dict[str, Hook] = {}

    def register(self, moment: str, hook: Hook, name: str | None = None) -> str:
        """Run ``hook(trainer, k)`` after every iteration (``moment="post_iteration"``)."""
        if moment != "post_iteration":
            raise ValueError(f"FVITrainer's only hook moment is 'post_iteration', got {moment!r}")
        name = name or getattr(hook, "__name__", type(hook).__name__)
        if name in self.hooks:
            raise ValueError(f"a hook named {name!r} is registered already")
        self.hooks[name] = hook
        return name

    def request_stop(self, reason: str) -> None:
        """End the run after the current iteration."""
        if self.stop_reason is None:
            self.stop_reason = reason

    @property
    def done(self) -> bool:
        return (self.stop_reason is not None or self.completed >= self.iterations
                or bool(self.frozen.all()))

    @property
    def wall_s(self) -> float:
        """Seconds of training and tests so far."""
        return self.train_s + self.test_s

    def run(self) -> History:
        """Iterate to the bound (or a stop request, or every learner frozen)."""
        while not self.done:
            self.iterate()
        return self.history

    def _update_frozen(self) -> None:
        """``V' <- polyak V + (1 - polyak) V'`` (``polyak = 1``: a copy of ``V``)."""
        with torch.no_grad():
            for f, p in zip(self.frozen_value.parameters(), self.value.parameters()):
                f.mul_(1 - self.polyak).add_(p, alpha=self.polyak)

    def iterate(self) -> None:
        """One iteration (module docstring), its test where due, and the hooks."""
        k = self.completed
        start = time.perf_counter()                # train_s: the data step's time included
        if self.experience is not None and self.experience.due(k):
            self.history.ensure(k)
            for name, v in self.experience(self).items():
                self.history.add(name)
                self.history[name][:, k] = v
        active = ~self.frozen
        if k == 0 or self.polyak == 1.0:
            self.frozen_value.load_state_dict(self.value.state_dict())
        else:
            self._update_frozen()
        params = list(self.value.parameters())
        good = [p.detach().clone() for p in params]
        x = self.sample(k)
        target = self.objective.target(self.frozen_value, x)
        finite_target = torch.isfinite(target).all(1).cpu()
        target = torch.where(finite_target.to(target.device)[:, None], target, 0)
        loss = self.objective.fit(self.value, x, target, self.optimizer, self.epochs,
                                  self.batch, self.generators,
                                  (active & finite_target).to(x.device), self.step_scale)
        finite_w = torch.stack([torch.isfinite(p.detach().flatten(1)).all(1)
                                for p in params]).all(0).cpu()
        bad = active & ~(finite_target & torch.isfinite(loss).cpu() & finite_w)
        if bool(bad.any()):
            self._freeze(bad, good, k, loss, finite_target)
        self.history.ensure(k)
        self.history["fit_loss"][:, k] = torch.where(self.frozen, torch.nan, loss.cpu().double())
        self.history["target_mean"][:, k] = torch.where(self.frozen, torch.nan,
                                                        target.mean(1).cpu().double())
        self.completed = k + 1
        self.train_s += time.perf_counter() - start
        last = self.completed >= self.iterations or self.stop_reason is not None
        if self.test is not None and (last or (self.test_every and self.completed
                                               % self.test_every == 0)):
            self.run_test(k)
        for hook in self.hooks.values():
            hook(self, k)

    def run_test(self, k: int) -> dict[str, torch.Tensor]:
        """The greedy test now, recorded as iteration ``k``'s."""
        start = time.perf_counter()
        results = self.test(self)
        self.test_s += time.perf_counter() - start
        for name, v in results.items():
            self.history.add(name)
            self.history[name][:, k] = v.detach().cpu().double()
        return results

    def _freeze(self, bad: torch.Tensor, good: list[torch.Tensor], k: int,
                loss: torch.Tensor, finite_target: torch.Tensor) -> None:
        """Put the learners in ``bad`` back at ``good`` and freeze them (module docstring); the
        record says whether the target or the fit failed."""
        with torch.no_grad():
            for p, g in zip(self.value.parameters(), good):
                mask = bad.to(p.device).view((-1,) + (1,) * (p.dim() - 1))
                p.copy_(torch.where(mask, g, p))
        for i in bad.nonzero().flatten().tolist():
            what = "fit" if bool(finite_target[i]) else "target"
            rec = {"learner": i, "iteration": k + 1, "what": what,
                   "value": str(float(loss[i])) if what == "fit" else "nan"}
            self.diverged.append(rec)
            cause = (f"fit loss {float(loss[i]):.4g}" if what == "fit" else
                     "a non-finite target: the model or the value gave NaN or inf")
            print(f"learner {i} diverged in iteration {k + 1} ({cause}); frozen at its last "
                  f"finite weights", flush=True)
        self.frozen |= bad
        if self.on_divergence == "stop":
            self.request_stop(f"learner {bad.nonzero()[0].item()} diverged")

    def state_dict(self) -> dict:
        """Everything needed to continue this run exactly (checkpoints)."""
        return {"value": self.value.state_dict(), "frozen_value": self.frozen_value.state_dict(),
                "optimizer": self.optimizer.state_dict(), "completed": self.completed,
                "history": self.history.data, "history_trials": self.history.trials,
                "frozen": self.frozen, "diverged": self.diverged, "train_s": self.train_s,
                "test_s": self.test_s,
                "experience": None if self.experience is None else self.experience.state_dict(),
                "hooks": {n: h.state_dict() for n, h in self.hooks.items()
                          if hasattr(h, "state_dict")}}

    def load_state_dict(self, state: dict) -> None:
        self.value.load_state_dict(state["value"])
        self.frozen_value.load_state_dict(state["frozen_value"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.history.ensure(state["history_trials"] - 1)
        for name, saved in state["history"].items():
            self.history.add(name)
            k = min(saved.shape[1], self.history.trials)
            self.history[name][:, :k] = saved[:, :k]
        self.completed = int(state["completed"])
        self.frozen = state["frozen"].clone()
        self.diverged = list(state["diverged"])
        self.train_s, self.test_s = float(state["train_s"]), float(state["test_s"])
        if self.experience is not None:
            self.experience.load_state_dict(state["experience"])
        for name, hook in self.hooks.items():
            if name in state["hooks"] and hasattr(hook, "load_state_dict"):
                hook.load_state_dict(state["hooks"][name])
