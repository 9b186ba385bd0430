"""How a trainer runs its step: eager, or as ``torch.compile`` graphs (``trainer.compile``).

The compiled step is the eager step's own code (``CTTrainer.whole_step``, ``learn_and_act``,
``plant_step``) given to ``torch.compile`` (inductor, ``dynamic=False``); the few places where
the two differ are those where tracing needs another formulation of the same arithmetic (the
gradients by ``torch.func.vjp``, the NRBF by its factors, random starts outside the graph),
each guarded by ``torch.compiler.is_compiling`` in its own module. A trainer without a fallback
policy and with an environment without a host clock compiles its whole step as one function
(one graph for the pendulum's fixed starts; random starts break it around their host draws,
with fixed shapes, so nothing recompiles); a trainer with a fallback policy (which acts where
the host has seen a learner diverge) compiles learning and acting as one graph
(``fullgraph=True``) and the plant step apart; an environment with a host clock
(``host_clock``: the docking, whose Python ticks decide which controller step is a plant step;
a Gymnasium vector environment, whose step is numpy and has no kernels) has its plant step run
eager around its own tensor kernels (``env.kernels()``), each one graph.

Each compiled function is a copy of the method with its own code object (``_own``): dynamo
keeps graphs and counts recompiles (``recompile_limit``) per code object, so one trainer's
graphs neither serve nor crowd out another's. A function that recompiles at every call (a
Python value that changes every step, in an environment that does not say ``host_clock``)
reaches dynamo's limit and then runs eager, by dynamo's own rule (its warning says so).

Modes:

- ``"false"``: eager (the reference; the population contract and the results of the thesis runs
  are those of this path).
- ``"true"``: compile; an error if ``torch.compile`` cannot run here.
- ``"auto"``: compile where the trainer has a value learner, ``torch.compile`` can run here and
  the run has at least ``AUTO_MIN_STEPS`` environment steps ahead, any dtype; else eager. A
  compile that fails before any of the step has run falls back to eager (a failure after a
  graph break, once part of the step ran, is raised). The decision is printed.

What is compiled is kept on disk by torch itself (inductor's FX-graph and AOTAutograd caches, on
by default, ``TORCHINDUCTOR_CACHE_DIR``): a later process with the same graphs compiles in a
few seconds, dynamo's trace of the step included (docs/performance.md).
"""

from __future__ import annotations

import os
import shutil
import time
import types
import warnings
from collections.abc import Callable
from typing import Any, Protocol

import torch
from omegaconf import DictConfig

from torch_ctrl.config import BOOLEAN, require
from torch_ctrl.errors import first_line

MODES = ("auto", "true", "false")
AUTO_MIN_STEPS = 10_000   # "auto": environment steps a run needs ahead to be compiled (a first
                          # compile, 10-40 s here, is about 10,000 eager steps of a small
                          # population; the default pendulum run has 21,000, the docking 500,000)
# inductor's checks of its inputs' sizes and strides repeat dynamo's guards (a tenth of a P=1
# step; docs/performance.md)
OPTIONS = {"size_asserts": False}


class Trainer(Protocol):
    """What a plan reads of its trainer (``CTTrainer``'s public members)."""

    env: Any
    learner: Any
    fallback: Any
    noise: Any
    trials: int | None
    max_steps: int | None
    completed: torch.Tensor
    learner_steps: int
    elapsed: float

    def whole_step(self, x: torch.Tensor, active: torch.Tensor) -> tuple: ...
    def learn_and_act(self, x: torch.Tensor, active: torch.Tensor) -> torch.Tensor: ...
    def plant_step(self, u: torch.Tensor, active: torch.Tensor) -> tuple: ...
    def state_dict(self) -> dict: ...


def mode_of(value: str | bool) -> str:
    """The mode named by ``value`` (YAML reads ``true``/``false`` as booleans)."""
    return {True: "true", False: "false"}.get(value, value) if isinstance(value, bool) else value


def validate(cfg: DictConfig) -> str:
    """Check ``trainer.compile`` (``ConfigError`` naming the key); returns the mode."""
    return mode_of(require(cfg, "trainer.compile", lambda v: mode_of(v) in MODES,
                           f"{BOOLEAN} or auto"))


def unavailable(trainer: Trainer) -> str | None:
    """Why ``torch.compile`` cannot run this trainer's step here (``None``: it can)."""
    if trainer.env.x.device.type == "cpu" and not (
            shutil.which(os.environ.get("CXX", "g++")) or shutil.which("c++")):
        return "no C++ compiler for inductor's CPU backend"
    return None


def steps_ahead(trainer: Trainer) -> int:
    """Environment steps the run has ahead, at most (trial-bounded runs: the longest trial the
    exploration noise is drawn for, else 1,000 steps, per trial left)."""
    if trainer.trials is None:
        return trainer.max_steps
    per_trial = getattr(trainer.noise, "steps_per_trial", 1000)
    return max(trainer.trials - int(trainer.completed.min()), 0) * per_trial


def _own(fn: Callable) -> Callable:
    """``fn`` (a function or bound method) as a function of its own code object (``_own`` in
    the module docstring), bound as ``fn`` was."""
    f = getattr(fn, "__func__", fn)
    own = types.FunctionType(f.__code__.replace(), f.__globals__, f.__name__, f.__defaults__,
                             f.__closure__)
    return types.MethodType(own, fn.__self__) if hasattr(fn, "__self__") else own


def _tensors(state: Any) -> list[torch.Tensor]:
    """The tensors of a nested state (dicts, lists, tuples), in order."""
    if isinstance(state, torch.Tensor):
        return [state]
    if isinstance(state, dict):
        state = list(state.values())
    if isinstance(state, (list, tuple)):
        return [t for v in state for t in _tensors(v)]
    return []


def _same(a: torch.Tensor, b: torch.Tensor) -> bool:
    """Equal, NaN where NaN (an unrun trial's history)."""
    return a.shape == b.shape and bool(((a == b) | ((a != a) & (b != b))).all())


class Plan:
    """Which functions a ``CTTrainer`` calls for its step, and why (``reason``).

    ``whole`` is the whole step as one compiled function (``CTTrainer.whole_step``), or
    ``None``: the trainer then calls ``learn_and_act`` and ``plant``, each compiled or eager.
    ``compile_s``: the first compiled calls' seconds; ``ready``: ``(learner steps, wall s less
    compile_s)`` when the compiled step was ready (a run's rate counts from there)."""

    def __init__(self, trainer: Trainer, mode: str | bool) -> None:
        mode = mode_of(mode)
        if mode not in MODES:
            raise ValueError(f"compile must be one of {MODES}, got {mode!r}")
        self.trainer, self.mode = trainer, mode
        self.active = False                  # the compiled functions are in use
        self.compile_s: float | None = None
        self.ready: tuple[int, float] | None = None
        self.whole = None
        self.learn_and_act = trainer.learn_and_act
        self.plant = trainer.plant_step
        self._kernels: list[tuple[object, str, Callable]] = []   # an environment's (host clock)
        self._uncompiled = 0
        self.reason = "trainer.compile=false: eager"
        if mode == "false":
            return
        why = self._eager_because()
        self.reason = f"trainer.compile={mode}: " + (f"eager ({why})" if why else "compiling")
        print(self.reason, flush=True)
        if why is None:
            self._compile()

    def _eager_because(self) -> str | None:
        """Why this trainer runs eager in this mode (``None``: it compiles)."""
        t, mode = self.trainer, self.mode
        if t.learner is None:                # a fixed or self-learning controller: no graph
            return "no value learner to compile"
        why = unavailable(t)
        if why is not None and mode == "true":
            raise RuntimeError(f"trainer.compile=true: cannot compile ({why})")
        ahead = steps_ahead(t)
        if why is None and mode == "auto" and ahead < AUTO_MIN_STEPS:
            why = (f"the run's {ahead} steps are fewer than {AUTO_MIN_STEPS:,}: compiling would "
                   f"not pay")
        return why

    def _compile(self) -> None:
        t = self.trainer
        self.compile_s, self.active = 0.0, True
        host_clock = getattr(t.env, "host_clock", False)
        if t.fallback is None and not host_clock:
            self.whole = self._first_call(self._compiled(t.whole_step), t.whole_step)
            return
        self.learn_and_act = self._first_call(self._compiled(t.learn_and_act, fullgraph=True),
                                              t.learn_and_act)
        if not host_clock:
            self.plant = self._first_call(self._compiled(t.plant_step), t.plant_step)
            return
        self._kernels = t.env.kernels()      # the step decides on Python counters: its kernels
        for owner, name, eager in self._kernels:
            setattr(owner, name, self._first_call(self._compiled(eager, fullgraph=True), eager,
                                                  (owner, name)))

    @staticmethod
    def _compiled(fn: Callable, fullgraph: bool = False) -> Callable:
        return torch.compile(_own(fn), dynamic=False, fullgraph=fullgraph, options=OPTIONS)

    def _first_call(self, compiled: Callable, eager: Callable,
                    kernel: tuple[object, str] | None = None) -> Callable:
        """``compiled`` wrapped so that its first call (the compile) is timed, and the step's
        compile time told once every compiled function has had it. In ``auto`` mode a failure
        there falls back to eager for the whole step (``eager`` does this call) where nothing
        of the step has run yet (the trainer's state is unchanged); a failure after part of it
        ran (the graph before a graph break) is raised: running the step eager would apply
        that part twice. ``kernel``: ``(owner, attribute)`` of an environment's kernel (one
        graph: a failure leaves nothing of it run), where the compiled function goes after its
        first call."""
        self._uncompiled += 1
        t = self.trainer

        def first(*args):
            start = time.perf_counter()
            before = ([v.clone() for v in _tensors(t.state_dict())]
                      if self.mode == "auto" and kernel is None else None)
            try:
                with warnings.catch_warnings():   # inductor's first lowering imports torch
                    warnings.filterwarnings(       # modules that warn of TorchScript (2.13)
                        "ignore", message=r"`torch\.jit\.", category=DeprecationWarning,
                        module=r"torch\.")
                    out = compiled(*args)
            except Exception as exc:            # noqa: BLE001 (any backend failure)
                if self.mode == "true" or not self.active:
                    raise
                after = _tensors(t.state_dict()) if before is not None else []
                if before is not None and not all(map(_same, before, after)):
                    raise RuntimeError(
                        "trainer.compile=auto: compiling failed after part of the step had run "
                        "(a graph break); it cannot be run again eager (trainer.compile=false "
                        f"runs eager): {exc}") from exc
                self._fall_back(exc)
                return eager(*args)
            self.compile_s += time.perf_counter() - start
            for name in ("whole", "learn_and_act", "plant"):
                if getattr(self, name) is first:
                    setattr(self, name, compiled)
            if kernel is not None:
                setattr(*kernel, compiled)
            self._uncompiled -= 1
            if self._uncompiled == 0:
                self.ready = (t.learner_steps, t.elapsed - self.compile_s)
                print(f"compiled the step in {self.compile_s:.1f} s", flush=True)
            return out
        return first

    def _fall_back(self, exc: Exception) -> None:
        t = self.trainer
        self.active, self.whole = False, None
        self.learn_and_act, self.plant = t.learn_and_act, t.plant_step
        for owner, name, eager in self._kernels:
            setattr(owner, name, eager)
        self.reason = f"trainer.compile=auto: eager (compiling failed: {first_line(exc)})"
        print(self.reason, flush=True)
