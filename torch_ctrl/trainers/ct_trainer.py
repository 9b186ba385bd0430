"""Trial loop of the continuous-time learner (thesis Algorithm 3.1) for a population.

The trainer wires already-built parts: a population environment (``ODETrials`` of a plant, the docking
``LateralTrials``: ``x``, ``dt``, ``metrics``, ``step(u, active) -> Transition``), a
``ValueLearner`` (or ``None`` for a fixed or self-learning controller such as PD or neuro-fuzzy),
a policy with its dynamics model, and exploration noise. Per step and for all ``P`` learners at
once it

1. evaluates ``V`` at ``x(t - dt)`` and ``x(t)`` with their gradients (autograd),
2. updates the value weights with the TD error (eq. 3.27-3.31), or with the terminal TD error
   ``(R - V(x(t - dt))) / dt`` where the last step failed with the one-off penalty ``R``, and,
   if the model learns, the model (eq. 3.35-3.36),
3. acts with the policy and filtered exploration (eq. 3.20, 3.37-3.38),
4. steps the plant; learners whose trial ended are recorded, those that restart start clean.

A run is bounded by ``trials`` per learner or by ``max_steps`` environment steps (time-based, as
the docking's 10,000 s, or ``trainer.env_steps``), exactly one. In a trial-bounded run a learner
that has finished its trials stays frozen; in a time-based run every learner steps to the end (a
shared plant clock). ``env_steps`` counts environment steps per learner (one plant step of each
learner: the batch's ``global_step``), not summed over the population: learner ``i`` of a
population is the same run as a population-1 run of seed ``s + i``, and a budget of ``n`` steps
gives each learner ``n`` (``learner_steps`` is the population's sum).

Hooks attach behaviour that differs between runs (logging, checkpoints, monitoring), each
registered by the moment it runs at (docs/architecture.md#hooks), ``register(moment, hook,
name=...)``: ``"post_step"`` ``hook(trainer, transition)`` after every environment step
(cheap); ``"post_learner_trial"`` ``hook(trainer, ended)`` when the learners in ``ended`` have
just finished a trial (what changes a learner goes here, keeping the population contract);
``"post_trial"`` ``hook(trainer, k)`` when every learner has finished trial ``k``;
``"interval"`` ``hook(trainer)`` every ``every`` steps. A hook with ``state_dict`` /
``load_state_dict`` is saved in the trainer's checkpoint under its name, so that adding or
removing a hook keeps older checkpoints loadable. ``request_stop(reason)`` ends a run early.

The environment's ``x`` must be rebound by ``step``, never written to in place (the trainer
keeps it as ``x(t - dt)`` without a copy; it may return the same tensor while its state is
held). ``compile`` (``trainer.compile``) runs the step as ``torch.compile`` graphs
(``torch_ctrl.trainers.compiled``; docs/performance.md), by the same code as eager. The
exploration filter's draws are refilled on the host (``FilteredNoise.refill``) and its step
taken with step 3.

Divergence (``on_divergence``): a non-finite TD error, value or model error of a learner is
caught before its weights are used again: the learner is put back at the weights it started
the step with and frozen, on the device (``torch.where``), and recorded there until the host
looks (every step eager or with ``"stop"``, every ``check_every`` steps compiled, and at trial
ends). ``"freeze"`` stops its learning (in a time-based run it keeps acting, by the
``fallback`` policy if one is given; in a trial-bounded one it stops stepping) and records it
in ``diverged``; the others go on. ``"stop"`` does the same and then stops the run. Either way
the run returns normally, so that its summary and checkpoint hold everything computed.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import torch

from torch_ctrl.ct.exploration import FilteredNoise
from torch_ctrl.ct.value import ValueEstimate, ValueLearner
from torch_ctrl.systems.transition import Transition
from torch_ctrl.trainers import compiled
from torch_ctrl.trainers.trajectory import Trajectory

TRAINER_METRICS = ("td_rms", "value_mean", "model_rms")
DIVERGENCE = ("TD error", "model error", "weights")
CHECK_EVERY = 100     # steps between the host's looks at a compiled step's divergence records
MOMENTS = ("post_trial", "post_learner_trial", "post_step", "interval")   # checkpoint order


@dataclass
class History:
    """Per-learner, per-trial results: each entry a ``(P, capacity)`` tensor (NaN: not run).

    The capacity grows (doubling) as trials are recorded, for time-based runs whose number of
    trials is not known in advance.
    """

    population: int
    trials: int
    names: Sequence[str] = ()
    data: dict[str, torch.Tensor] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in self.names:
            self.data.setdefault(name, self._empty(self.trials))

    def _empty(self, n: int) -> torch.Tensor:
        return torch.full((self.population, n), float("nan"), dtype=torch.float64)

    def add(self, name: str) -> None:
        """A new metric ``name``, NaN everywhere (kept if it exists)."""
        self.data.setdefault(name, self._empty(self.trials))

    def ensure(self, k: int) -> None:
        """Make room for trial index ``k``."""
        if k < self.trials:
            return
        grow = max(k + 1, 2 * self.trials, 8) - self.trials
        for name, t in self.data.items():
            self.data[name] = torch.cat([t, self._empty(grow)], 1)
        self.trials += grow

    def __getitem__(self, name: str) -> torch.Tensor:
        return self.data[name]


def _all_finite(p: torch.Tensor) -> torch.Tensor:
    """Per learner (dim 0), whether every entry of ``p`` is finite: ``(P,)`` bool, by the
    largest magnitude (finite exactly where all are; NaN propagates), a vectorised reduction
    where ``isfinite(...).all`` is a boolean one."""
    return torch.isfinite(p.flatten(1).abs().amax(1))


def _json_number(v: torch.Tensor) -> float | str:
    """A float for JSON, or its name (``"inf"``, ``"nan"``) where it is not finite."""
    f = float(v)
    return f if torch.isfinite(v) else str(f)


Hook = Callable[..., None]   # by moment: (trainer, transition), (trainer, ended), (trainer, k),
                             # (trainer)


class CTTrainer:
    """Runs a population through Algorithm 3.1.

    Args:
        env: population environment (see the module docstring).
        learner: value learner, or ``None`` (the policy then acts on the state alone).
        policy: ``act(x, grad_x, noise) -> u``; its ``model`` may learn (``model.learns``); a
            policy with ``observe(transition, x_next)`` learns on its own after each step.
        noise: exploration noise, or ``None`` for greedy actions.
        trials: trials per learner (``None`` with ``max_steps``: a time-based run).
        max_steps: environment steps of a time-based run.
        learn: update value and model weights (``False`` for test trials, figure 5.4).
        early_stop: stop once every learner has had a successful trial (``success`` metric).
        on_divergence: ``"freeze"`` or ``"stop"`` (module docstring).
        fallback: a policy (``act(x)``) that commands the frozen learners of a time-based run
            (the docking's lateral PD law), or ``None``: they act with their frozen weights.
        compile: ``"false"`` (eager), ``"true"`` or ``"auto"``: the step as ``torch.compile``
            graphs (``torch_ctrl.trainers.compiled``).
        plant: the plant ``env`` runs (``torch_ctrl.systems.plant``), kept for those who draw
            or test the trained learners (the ``ct`` task's test trial and figures); unused here.
        action_cost: ``u -> h(u)`` ``(P,)`` subtracted from each step's reward rate (eq. 3.19,
            ``ct.action_cost``; not from a penalty: a terminal one-off or a penalty second,
            ``Transition.penalised``), or ``None``.
    """

    def __init__(self, env, learner: ValueLearner | None, policy, noise: FilteredNoise | None,
                 trials: int | None, learn: bool = True, early_stop: bool = False,
                 record_trajectory: bool = False, max_steps: int | None = None,
                 on_divergence: str = "freeze", fallback=None, compile: str = "false",
                 plant=None, action_cost: Callable[[torch.Tensor], torch.Tensor] | None = None
                 ) -> None:
        if (trials is None) == (max_steps is None):
            raise ValueError("give exactly one of trials and max_steps")
        if on_divergence not in ("freeze", "stop"):
            raise ValueError(f"on_divergence must be 'freeze' or 'stop', got {on_divergence!r}")
        self.env, self.learner, self.policy, self.noise = env, learner, policy, noise
        self.fallback, self.plant, self.action_cost = fallback, plant, action_cost
        self.model = getattr(policy, "model", None)
        self.trials, self.max_steps = trials, max_steps
        self.learn, self.early_stop, self.on_divergence = learn, early_stop, on_divergence
        self.hooks: dict[str, dict[str, Hook]] = {m: {} for m in MOMENTS}   # moment: name: hook
        self.every: dict[str, int] = {}        # an interval hook's steps, by name
        self.P = env.P
        own = TRAINER_METRICS if learner is not None else ()
        self.history = History(self.P, trials if trials is not None else 8,
                               tuple(env.metrics) + own)
        self.completed = torch.zeros(self.P, dtype=torch.long)
        self.reported = 0
        self.global_step = 0
        self._learner_steps = 0                 # host part of learner_steps ...
        self.wall_s = 0.0
        self._run_start: float | None = None
        self.stop_reason: str | None = None
        self.diverged: list[dict] = []
        self.record_trajectory = record_trajectory
        self.trajectory = Trajectory()      # globally indexed, trimmed to what hooks need
        dtype, device = env.x.dtype, env.x.device
        self._acc = {k: torch.zeros(self.P, dtype=dtype, device=device)
                     for k in ("td_sq", "value", "model_sq", "n")}
        self.frozen = torch.zeros(self.P, dtype=torch.bool, device=device)
        self._frozen_cpu = torch.zeros(self.P, dtype=torch.bool)             # its host copy
        self._steps_dev = torch.zeros((), dtype=torch.long, device=device)   # ... device part
        self._trial_dev = torch.zeros(self.P, dtype=torch.long, device=device)  # completed
        self._running = torch.ones(self.P, dtype=torch.bool, device=device)  # trials left
        self.x_prev = env.x.clone()
        action_dim = self.model.action_dim if self.model is not None else policy.action_dim
        self.u_prev = torch.zeros(self.P, action_dim, dtype=dtype, device=device)
        self.has_prev = torch.zeros(self.P, dtype=torch.bool, device=device)
        self.terminal = torch.zeros(self.P, dtype=torch.bool, device=device)
        self._reward = torch.zeros(self.P, dtype=dtype, device=device)
        self._params = self._learned_params()
        # divergence found in a step, recorded on the device until the host looks: per learner
        # (code, trial, env step, value, V, global step); see _flush_divergence
        self._div = torch.zeros(self.P, 6, dtype=dtype, device=device)
        self._pending = torch.zeros(self.P, dtype=torch.bool, device=device)
        self._gstep_dev = torch.zeros((), dtype=torch.long, device=device)
        # compiled: what the value learner reuses for x(t - dt), from the last step's x(t)
        self._reuse: list[torch.Tensor] | None = None
        self._reuse_key: tuple | None = None
        self.compiled = compiled.Plan(self, compile)

    def register(self, moment: str, hook: Hook, name: str | None = None,
                 every: int | None = None) -> str:
        """Run ``hook`` at ``moment`` (``MOMENTS``; the module docstring says its call),
        ``"interval"`` every ``every`` steps; returns its name, which keys its state in
        checkpoints (default: the hook's function or class name, numbered where taken)."""
        if moment not in MOMENTS:
            raise ValueError(f"hook moment must be one of {MOMENTS}, got {moment!r}")
        if (every is not None) != (moment == "interval") or (every is not None and every < 1):
            raise ValueError("an 'interval' hook, and only one, takes every >= 1 steps")
        taken = {n for hooks in self.hooks.values() for n in hooks}
        if name is None:
            base = getattr(hook, "__name__", type(hook).__name__)
            name = next(n for n in (base, *(f"{base}#{k}" for k in range(2, len(taken) + 3)))
                        if n not in taken)
        elif name in taken:
            raise ValueError(f"a hook named {name!r} is registered already")
        self.hooks[moment][name] = hook
        if every is not None:
            self.every[name] = every
        return name

    def _run_hooks(self, moment: str, *args) -> None:
        for hook in self.hooks[moment].values():
            hook(self, *args)

    # ------------------------------------------------------------------ run control
    @property
    def active(self) -> torch.Tensor:
        """Learners that step: all in a time-based run; those with trials left (and not
        diverged) in a trial-bounded one."""
        if self.trials is None:
            return self._running
        return self._running & ~self.frozen

    def _refresh_running(self) -> None:
        """Device copies of ``completed`` (after trial ends and loads; no per-step copies)."""
        device = self.frozen.device
        self._trial_dev = self.completed.to(device)
        if self.trials is not None:
            self._running = (self.completed < self.trials).to(device)

    @property
    def check_every(self) -> int:
        """Steps between the host's looks at the divergence records: every step eager (as
        cheap as the look it replaces) or with ``"stop"``, ``CHECK_EVERY`` compiled."""
        return CHECK_EVERY if self.compiled.active and self.on_divergence != "stop" else 1

    @property
    def learner_steps(self) -> int:
        """Steps taken by active learners, summed over learners (counted on the device)."""
        return self._learner_steps + int(self._steps_dev)

    @learner_steps.setter
    def learner_steps(self, value: int) -> None:
        self._learner_steps = int(value)
        self._steps_dev.zero_()

    @property
    def env_steps(self) -> int:
        """Environment steps per learner so far (module docstring): every learner of a
        time-based run has taken this many; in a trial-bounded one a learner that finished its
        trials earlier, fewer."""
        return self.global_step

    @property
    def done(self) -> bool:
        if self.stop_reason is not None:
            return True
        frozen = self._frozen_cpu
        if self.early_stop and "success" in self.history.data:
            ok = (self.history["success"] == 1).any(1) | frozen
            if bool(ok.all()):
                return True
        if self.trials is None:
            return self.global_step >= self.max_steps
        return not bool(((self.completed < self.trials) & ~frozen).any())

    def request_stop(self, reason: str) -> None:
        """End the run after the current step (the reason is kept in ``stop_reason``)."""
        if self.stop_reason is None:
            self.stop_reason = reason

    @property
    def elapsed(self) -> float:
        """Seconds spent in ``run`` so far, over all runs of this (possibly resumed) trainer."""
        running = time.perf_counter() - self._run_start if self._run_start is not None else 0.0
        return self.wall_s + running

    def run(self) -> History:
        """Step until the run's bound (or early stop, or a stop request); returns the history."""
        self._run_start = time.perf_counter()
        try:
            while not self.done:
                self.step()
        finally:
            self._flush_divergence()
            self.wall_s, self._run_start = self.elapsed, None
        return self.history

    # ------------------------------------------------------------------ one step
    def step(self) -> None:
        """One step of every learner (module docstring); the host looks at the device once,
        for restarts and trial ends (and eager, or with ``"stop"``, for divergence)."""
        env = self.env
        x = env.x                                   # rebound by env.step, never written to
        active = self.active
        if self.noise is not None:
            self.noise.refill()                     # its step is taken in learn_and_act
        plan = self.compiled
        if plan.active:
            self._check_reuse()
        if plan.whole is not None:                  # steps 1-4 as one function
            u, tr, restart, flags = plan.whole(x, active)
        else:
            u = plan.learn_and_act(x, active)
            if self.fallback is not None and bool(self._frozen_cpu.any()):  # host copy: no sync
                u = torch.where(self.frozen[:, None], self.fallback.act(x), u)
            self.x_prev, self.u_prev = x, u
            tr, restart, flags = plan.plant(u, active)  # finished learners stay frozen
        if self.record_trajectory:
            self.trajectory.append((x, u))
        if hasattr(self.policy, "observe"):
            self.policy.observe(tr, env.x)
        self._end_step(tr, active, restart, flags)

    def whole_step(self, x: torch.Tensor, active: torch.Tensor
                   ) -> tuple[torch.Tensor, Transition, torch.Tensor, torch.Tensor]:
        """Steps 1-4 as one function, for a trainer without a fallback policy: what
        ``torch.compile`` turns into one graph where the environment allows (the pendulum's
        fixed starts)."""
        u = self.learn_and_act(x, active)
        self.x_prev, self.u_prev = x, u
        return (u, *self.plant_step(u, active))

    def learn_and_act(self, x: torch.Tensor, active: torch.Tensor) -> torch.Tensor:
        """Steps 1-3 of the module docstring: the part of a step that ``torch.compile`` may
        turn into one graph (no host syncs when compiling), the exploration filter's step
        (after the host's ``refill``) included; returns the action ``(P, m)``."""
        n = self.noise.step(active) if self.noise is not None else None
        learner = self.learner
        grad_x, value = None, None
        if learner is not None:
            est = learner.evaluate(self.x_prev, x, self._reuse)
            self._reuse = est.reuse                 # compiled NRBF only; else None
            grad_x, value = est.grad_x, est.value
            if self.learn:
                self._learn(est, x, active)
            self._acc["value"] += torch.where(active, est.value, 0)
            self._acc["n"] += active.to(est.value.dtype)
        noise = None
        if n is not None:
            noise = self.noise.sigma(value, self._trial_dev)[:, None] * n
        return self.policy.act(x, grad_x, noise).detach()

    def _check_reuse(self) -> None:
        """Before a compiled step: the value learner reuses for ``x(t - dt)`` what the last
        compiled step computed for its ``x(t)``, which is ``x(t - dt)`` now wherever it is
        learned from (a restarted learner's ``x(t - dt)`` is its start state, but it learns
        nothing at the next step); unless there was no such step (the first, a loaded state) or
        the features have changed since (SOM placement): then it is computed here."""
        key = self.learner.features_key()
        if self._reuse is None or key != self._reuse_key:
            self._reuse, self._reuse_key = self.learner.reusable(self.x_prev), key

    def plant_step(self, u: torch.Tensor, active: torch.Tensor
                   ) -> tuple[Transition, torch.Tensor, torch.Tensor]:
        """Step 4: the plant step, the masks of the next step and the restarts (compiled with
        the rest where the environment allows); returns the transition, the restart mask (a
        restart that is not a failure) and ``(any restarted, any ended)``."""
        tr = self.env.step(u, active)
        if self.action_cost is not None:           # the reward less h(u) of eq. 3.19
            penalty = tr.terminated if tr.penalised is None else tr.penalised | tr.terminated
            tr = tr._replace(reward=torch.where(penalty, tr.reward,
                                                tr.reward - self.action_cost(u)))
        restart = tr.restarted & ~tr.terminated
        self.has_prev = torch.where(active, ~restart, self.has_prev)
        self.terminal = torch.where(active, tr.terminated, self.terminal)
        self._steps_dev += active.sum()
        self._gstep_dev += 1
        if torch.compiler.is_compiling():   # in the graph; eager, the host restarts (_end_step)
            self._restart(restart)
        return tr, restart, torch.stack([tr.restarted.any(), tr.ended.any()])

    def _restart(self, restart: torch.Tensor) -> None:
        """The learners in ``restart`` start their next trial clean (Algorithm 3.1): no
        traces, and ``x(t - dt)`` their start state (so that the next step learns nothing
        across the jump), by ``torch.where``. Idempotent: the host repeats a graph's restart.
        Eager, it runs only at a step where some learner restarted, so that ``x(t - dt)`` stays
        the very tensor whose NRBF features the next step reuses (``ValueLearner.evaluate``)."""
        if self.learner is not None:
            self.learner.reset_traces(restart)
        self.x_prev = torch.where(restart[:, None], self.env.x, self.x_prev)

    def _end_step(self, tr: Transition, active: torch.Tensor, restart: torch.Tensor,
                  flags: torch.Tensor) -> None:
        """Host bookkeeping after the plant step: restarts, divergence, trial ends and hooks."""
        self._reward = tr.reward
        self.global_step += 1
        restarted, ended = flags.tolist()
        if restarted:
            self._restart(restart)
            if self.noise is not None:
                self.noise.reset(tr.restarted)
        self._run_hooks("post_step", tr)
        if ended or self.global_step % self.check_every == 0:
            self._flush_divergence()
        if ended:
            self._end_trials(tr.ended & active, tr.metrics)  # ... before hooks checkpoint
        for name, hook in self.hooks["interval"].items():
            if self.global_step % self.every[name] == 0:
                hook(self)

    def _learn(self, est: ValueEstimate, x: torch.Tensor, active: torch.Tensor) -> None:
        """TD update (terminal where the last step failed), then the model update; a learner
        whose TD error, value, model error or weights become non-finite is put back at the
        weights it started the step with and frozen (``_freeze``)."""
        learner = self.learner
        good = [p.detach().clone() for p in self._params]   # the last finite weights
        update = self.has_prev & active & ~self.frozen
        delta = learner.td_error(self._reward, est)
        delta = torch.where(self.terminal, (self._reward - est.value_prev) / learner.dt, delta)
        bad_td = update & ~(torch.isfinite(delta) & torch.isfinite(est.value))
        update = update & ~bad_td
        delta = torch.where(update, delta, 0)      # nothing non-finite reaches a masked learner
        learner.update(delta, est, update)
        self._acc["td_sq"] += torch.where(update, delta ** 2, 0)
        term = self.terminal & active
        learner.reset_traces(term)                  # a failed trial ends here
        self.terminal &= ~active
        err = None
        bad_model = torch.zeros_like(update)
        if self.model is not None and self.model.learns:   # not on the jump to a restart
            update = update & ~term
            err = self.model.update(self.x_prev, self.u_prev, x, self.env.dt, update)
            bad_model = update & ~torch.isfinite(err)
            update = update & ~bad_model
            self._acc["model_sq"] += torch.where(update, err, 0)
        finite = torch.stack([_all_finite(p.detach()) for p in self._params]).all(0)
        bad_w = update & ~finite
        self._freeze(good, bad_td, bad_model, bad_w, delta, err, est.value)

    def _freeze(self, good: list[torch.Tensor], bad_td: torch.Tensor, bad_model: torch.Tensor,
                bad_w: torch.Tensor, delta: torch.Tensor, err: torch.Tensor | None,
                value: torch.Tensor) -> None:
        """Restore and freeze the newly diverged learners by ``torch.where`` (no host sync),
        and keep the first record of each on the device until ``_flush_divergence``."""
        newly = bad_td | bad_model | bad_w
        with torch.no_grad():
            for g, p in zip(good, self._params):
                p.copy_(torch.where(newly.view((-1,) + (1,) * (p.dim() - 1)), g, p))
        dtype = value.dtype
        code = torch.where(bad_td, 0, torch.where(bad_model, 1, 2)).to(dtype)
        values = delta if err is None else torch.where(bad_model, err, delta)
        steps = getattr(self.env, "steps", None)
        steps = steps.to(dtype) if steps is not None else torch.full_like(value, -1)
        rec = torch.stack([code, self._trial_dev.to(dtype), steps, values, value,
                           self._gstep_dev.to(dtype).expand_as(value)], 1)
        self._div.copy_(torch.where(newly[:, None], rec, self._div))
        self._pending |= newly
        self.frozen |= newly

    def _flush_divergence(self) -> None:
        """Records and messages of the divergences the steps found (host side). The
        environment's time of a record (``env.time``, where it has one) is reconstructed from
        the steps taken since, ``dt`` each."""
        if not bool(self._pending.any()):
            return
        idx = self._pending.nonzero().flatten().tolist()
        rows = self._div[self._pending].cpu()
        steps = getattr(self.env, "steps", None)
        now = getattr(self.env, "time", None)
        for i, row in zip(idx, rows):
            g = int(row[5])
            rec = {"learner": i, "trial": int(row[1]) + 1,
                   "step": int(row[2]) if steps is not None else None, "global_step": g,
                   "time": now - (self.global_step - g) * self.env.dt if now is not None
                   else None,
                   "what": DIVERGENCE[int(row[0])], "value": _json_number(row[3]),
                   "V": _json_number(row[4])}
            self.diverged.append(rec)
            print(f"learner {i} diverged in trial {rec['trial']} at global step {g}: "
                  f"{rec['what']}={float(rec['value']):.4g}, V={float(rec['V']):.4g}; frozen "
                  f"at its last finite weights", flush=True)
        self._frozen_cpu |= self._pending.cpu()
        self._pending.zero_()
        if self.trials is not None and bool((~self._frozen_cpu).any()):
            self._report()
        if self.on_divergence == "stop":
            self.request_stop(f"learner {idx[0]} diverged")

    def _learned_params(self) -> list[torch.Tensor]:
        params = list(self.learner.params) if self.learner is not None else []
        if self.model is not None and self.model.learns:
            params += list(self.model.params)
        return params

    def _end_trials(self, ended: torch.Tensor, metrics: dict[str, torch.Tensor]) -> None:
        acc = self._acc
        values = dict(metrics)
        if self.learner is not None:
            n = acc["n"].clamp(min=1)
            values.update(td_rms=(acc["td_sq"] / n).sqrt(), value_mean=acc["value"] / n,
                          model_rms=(acc["model_sq"] / n).sqrt())
        idx = ended.nonzero().flatten().tolist()
        self.history.ensure(int(self.completed[idx].max()) if idx else 0)
        cpu = {name: v.detach().cpu() for name, v in values.items()}
        for i in idx:
            k = int(self.completed[i])
            for name, v in cpu.items():
                self.history[name][i, k] = float(v[i])
            self.completed[i] += 1
        self._refresh_running()
        for a in acc.values():
            a[ended] = 0
        self._run_hooks("post_learner_trial", ended)
        self._trim_trajectory()
        self._report()

    def _trim_trajectory(self) -> None:
        """Forget the recorded steps no hook needs any more (hooks that read the trajectory
        say from where with ``trajectory_needed_from``, or ``None`` for nothing; with no such
        hook, nothing is forgotten)."""
        needs = [h.trajectory_needed_from(self) for hooks in self.hooks.values()
                 for h in hooks.values() if hasattr(h, "trajectory_needed_from")]
        if self.record_trajectory and needs and None not in needs:
            self.trajectory.trim(min(needs))

    def _report(self) -> None:
        """Run the ``"post_trial"`` hooks of every trial all running learners have finished (diverged
        learners, frozen in a trial-bounded run, do not hold the others' reports back)."""
        running = ~self._frozen_cpu
        # every learner frozen: the reports follow the trials finished (under a fallback policy
        # frozen learners still end trials, the docking's)
        bound = int(self.completed[running].min() if bool(running.any())
                    else self.completed.max())
        if self.trials is not None:
            bound = min(bound, self.trials)
        while self.reported < bound:
            k = self.reported
            self.reported += 1                      # a checkpoint taken in a hook is complete
            self._run_hooks("post_trial", k)

    # ------------------------------------------------------------------ checkpoints
    def _stateful_hooks(self) -> dict[str, Hook]:
        """The hooks with ``state_dict``, by name, in ``MOMENTS`` order."""
        return {name: h for moment in MOMENTS for name, h in self.hooks[moment].items()
                if hasattr(h, "state_dict")}

    def state_dict(self) -> dict:
        """Everything needed to continue this run exactly (checkpoints)."""
        self._flush_divergence()
        learns = self.model is not None and self.model.learns
        return {"value": self.learner.value.state_dict() if self.learner is not None else None,
                "learner": self.learner.state_dict() if self.learner is not None else None,
                "model": self.model.state_dict() if learns else None,
                "policy": (self.policy.state_dict() if hasattr(self.policy, "state_dict")
                           else None),
                "env": self.env.state_dict(),
                "noise": self.noise.state_dict() if self.noise is not None else None,
                "history": self.history.data, "history_trials": self.history.trials,
                "completed": self.completed, "reported": self.reported,
                "global_step": self.global_step, "learner_steps": self.learner_steps,
                "wall_s": self.elapsed, "acc": self._acc, "x_prev": self.x_prev,
                "u_prev": self.u_prev, "has_prev": self.has_prev, "terminal": self.terminal,
                "frozen": self.frozen, "diverged": self.diverged, "reward": self._reward,
                "hooks": {name: h.state_dict() for name, h in self._stateful_hooks().items()},
                "trajectory": (self.trajectory.state_dict() if self.record_trajectory
                               else None)}

    def load_state_dict(self, state: dict) -> None:
        device = self.env.x.device
        to = lambda t: t.to(device) if isinstance(t, torch.Tensor) else t  # noqa: E731
        if self.learner is not None:
            self.learner.value.load_state_dict(state["value"])
            self.learner.load_state_dict(state["learner"])
        if self.model is not None and self.model.learns:
            self.model.load_state_dict(state["model"])
        if state.get("policy") is not None:
            self.policy.load_state_dict(state["policy"])
        self.env.load_state_dict(state["env"])
        if self.noise is not None:
            self.noise.load_state_dict({k: to(v) for k, v in state["noise"].items()})
        saved_trials = state.get("history_trials", self.history.trials)
        if self.trials is None:
            self.history.ensure(saved_trials - 1)
        for name, saved in state["history"].items():     # a resumed run may run more trials
            k = min(saved.shape[1], self.history.trials)
            self.history[name][:, :k] = saved[:, :k]
        for key in ("reported", "global_step", "learner_steps", "wall_s"):
            setattr(self, key, state[key])
        self.completed = state["completed"].clone()
        self.diverged = list(state.get("diverged", []))
        for key in ("x_prev", "u_prev", "has_prev", "terminal", "frozen"):
            if key in state:
                setattr(self, key, to(state[key]).clone())
        self._frozen_cpu = self.frozen.cpu()
        self._reuse = None
        self._gstep_dev.fill_(self.global_step)
        self._refresh_running()
        self._acc = {k: to(v).clone() for k, v in state["acc"].items()}
        self._reward = to(state["reward"]).clone()
        hooks, saved = self._stateful_hooks(), state.get("hooks", {})
        if isinstance(saved, list):     # written before hooks had names: by position, in the
            saved = dict(zip(hooks, saved))   # order of the lists then (MOMENTS's order)
        for name, hook in hooks.items():      # a hook added since starts fresh; one removed is
            if name in saved:                 # left in the file
                hook.load_state_dict(saved[name])
        if self.record_trajectory and state.get("trajectory") is not None:
            self.trajectory.load_state_dict(state["trajectory"])
