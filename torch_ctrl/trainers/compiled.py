"""How a trainer runs its step: eager, or as ``torch.compile`` graphs (``trainer.compile``).

A step has two parts (``CTTrainer``): learning and acting (value evaluation with its gradients,
TD error, trace and weight update, model update, divergence masks, exploration amplitude and the
greedy action, eq. 3.20-3.38) and the plant step with the next step's masks and restarts.
Compiled, a trainer without a fallback policy runs both as one function
(``CTTrainer._whole_step``): one graph where the environment resets by ``torch.where`` (the
pendulum's fixed starts), with graph breaks where it draws its learners' start states on the
host (the pendulum's random starts: a function dynamo does not trace, of fixed shapes, so that
nothing recompiles as the number of restarting learners changes); its first call loads the
step precompiled by an earlier run where one is saved (``torch_ctrl.trainers.precompiled``). A
trainer with a fallback policy (which acts where the host has seen a learner diverge) compiles
learning and acting as one graph (``fullgraph=True``) and the plant step apart, watched for
recompiles; an environment with a host clock (``host_clock``: the docking, whose Python ticks
decide which controller step is a plant step) has its plant step run eager around its own
tensor kernels (``env.kernels()``), each compiled as one graph. The gradients still come
from autograd, through ``torch.func.vjp`` (``ValueLearner.evaluate``, ``LearnedModel.update``
and ``gain_vjp`` switch to it while compiling). Divergence is then found on the device and
recorded there (``CTTrainer._freeze_on_device``); the host reads the records every
``CTTrainer.check_every`` steps and at trial ends. A compiled plant step that recompiles at
every step (a Python clock in an environment that does not say ``host_clock``) goes back to
eager, learning and acting staying compiled; the message names the frames that recompiled.

Modes:

- ``"false"``: eager (the reference; the population contract and the results of the thesis runs
  are those of this path).
- ``"true"``: compile; an error if ``torch.compile`` cannot run here.
- ``"auto"``: eager in float64 (the dtype of exact comparisons, whose results compiling would
  change in the last bits); otherwise run ``PROBE_STEPS`` eager steps, estimate the run's
  remaining eager time from them and compile only where that exceeds the compile time plus the
  compiled run (a compile time measured before with the same graphs, kept in
  ``torch_ctrl_compile_times.json`` in the inductor cache directory, or ``COLD_COMPILE_S``);
  falls back to eager, saying why, where compiling is not possible or fails before any of the
  step has run (a failure after a graph break, once part of the step ran, is raised).
  The decision is printed.

Inductor's FX-graph cache (on by default, ``TORCHINDUCTOR_CACHE_DIR``) makes a second run with
the same graphs compile in a fraction of the first run's time, but dynamo still traces the step
in every process. Where the whole step is one graph (and ``precompile``, ``trainer.precompile``),
its first call goes to
``torch_ctrl.trainers.precompiled`` instead: a step saved beside that cache for the trainer's
signature is loaded without tracing (about a second, where its sources, CPU vector ISA and
guards still hold), else the step is traced as one graph and saved (over a damaged or stale
file); each later call runs it where its guards pass, else ``torch.compile``'s step from then
on. ``auto`` counts a saved step's load time as its compile time. A trainer without a value
learner (a fixed or self-learning controller) always runs eager.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING

import torch
from omegaconf import DictConfig

from torch_ctrl.config import BOOLEAN, require, require_bool
from torch_ctrl.errors import first_line
from torch_ctrl.trainers import precompiled

if TYPE_CHECKING:
    from torch_ctrl.trainers.ct_trainer import CTTrainer

MODES = ("auto", "true", "false")
PROBE_STEPS = 20          # eager steps timed by "auto" before it decides
COLD_COMPILE_S = 40.0     # compile time assumed where none was measured (2 shared CPU cores)
LOAD_FLOOR_S = 2.0        # what loading a precompiled step may take (1-2 s measured): auto
                          # looks for one only where a compiled run would save more
EXPECTED_SPEEDUP = 4.0    # compiled over eager step time assumed by "auto" (measured: 3.3-10)
RECOMPILE_LIMIT = 64      # graphs per function: each trainer (population, parts) adds its own
WATCH_STEPS = 50          # compiled plant steps watched for recompiles ...
MAX_NEW_GRAPHS = 4        # ... and the new graphs after its first call that make it eager
# inductor's checks of its inputs' sizes and strides repeat dynamo's guards (a tenth of a P=1
# step; docs/performance.md)
OPTIONS = {"size_asserts": False}


def mode_of(value: str | bool) -> str:
    """The mode named by ``value`` (YAML reads ``true``/``false`` as booleans)."""
    return {True: "true", False: "false"}.get(value, value) if isinstance(value, bool) else value


def validate(cfg: DictConfig) -> str:
    """Check ``trainer.compile`` and ``trainer.precompile`` (``ConfigError`` naming the key);
    returns the mode."""
    value = require(cfg, "trainer.compile", lambda v: mode_of(v) in MODES,
                    f"{BOOLEAN} or auto")
    require_bool(cfg, "trainer.precompile")
    return mode_of(value)


def unavailable(trainer: CTTrainer) -> str | None:
    """Why ``torch.compile`` cannot run this trainer's step here (``None``: it can)."""
    if trainer.env.x.device.type == "cpu" and not (
            shutil.which(os.environ.get("CXX", "g++")) or shutil.which("c++")):
        return "no C++ compiler for inductor's CPU backend"
    return None


def _cache_file() -> Path:
    """Beside inductor's cache: ``TORCHINDUCTOR_CACHE_DIR``, else inductor's own default
    directory (``default_cache_dir``: named after the user, or the uid where there is no user
    name)."""
    from torch._inductor.runtime.cache_dir_utils import default_cache_dir  # no torch imports
    root = os.environ.get("TORCHINDUCTOR_CACHE_DIR") or default_cache_dir()
    return Path(root).absolute() / "torch_ctrl_compile_times.json"


def _signature(trainer: CTTrainer) -> str:
    """What the compiled graphs depend on: the parts' types, the approximator's weight shapes,
    population, dtype, device, the start rule, whether there is a fallback policy and the torch
    version."""
    value = trainer.learner.value
    sizes = ",".join("x".join(map(str, p.shape)) for p in trainer.learner.params)
    parts = [type(trainer.env).__name__, type(value).__name__, sizes,
             type(trainer.model).__name__ if trainer.model is not None else "none",
             type(trainer.noise).__name__, str(trainer.P), str(trainer.env.x.dtype),
             trainer.env.x.device.type, str(trainer.learn),
             str(getattr(getattr(trainer.env, "spec", None), "start", "-")),
             "fallback" if trainer.fallback is not None else "no-fallback", torch.__version__]
    return "/".join(parts)


def _read_times(path: Path) -> dict:
    """The remembered compile times (``{}`` where the file is missing, unreadable or not a JSON
    object: it is a cache)."""
    try:
        known = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return known if isinstance(known, dict) else {}


def _unique_graphs() -> int:
    """Graphs dynamo has compiled in this process (imported here: eager runs never load
    dynamo)."""
    from torch._dynamo.utils import counters
    return counters["stats"]["unique_graphs"]


def _last_compilation():
    """Dynamo's newest compilation record (``None``: none yet)."""
    from torch._dynamo.utils import get_compilation_metrics
    metrics = get_compilation_metrics()
    return metrics[-1] if metrics else None


def _frames_after(last) -> list[tuple[str, str]]:
    """The frames (function, file:line) dynamo compiled after its record ``last`` (of the 64
    newest it keeps), each with the guard that failed (``""``: a first compile)."""
    from torch._dynamo.utils import get_compilation_metrics
    metrics = get_compilation_metrics()
    ids = [id(m) for m in metrics]
    new = metrics[ids.index(id(last)) + 1:] if id(last) in ids else metrics
    out = []
    for m in new:
        reason = (getattr(m, "recompile_reason", None) or "").strip().splitlines()
        guard = precompiled.guard_in_words(reason[0]) if reason else ""
        out.append((f"{m.co_name} ({Path(m.co_filename or '?').name}:{m.co_firstlineno})",
                    guard))
    return out


_compiled_in_process = False   # a step compiled here already (later compiles are warmer)


class Plan:
    """Which functions a ``CTTrainer`` calls for its step, and why (``reason``).

    ``whole`` is the whole step as one compiled function (``CTTrainer._whole_step``), or
    ``None``: the trainer then calls ``learn_and_act`` and ``plant``, each compiled or eager."""

    def __init__(self, trainer: CTTrainer, mode: str | bool, precompile: bool = True) -> None:
        mode = mode_of(mode)
        if mode not in MODES:
            raise ValueError(f"compile must be one of {MODES}, got {mode!r}")
        self.trainer, self.mode, self.precompile = trainer, mode, precompile
        self.active = False                  # the compiled functions are in use
        self.compile_s: float | None = None  # measured on the first compiled calls
        # (learner steps, wall s less compile_s) when the compiled step was ready: the rate
        # a run reports counts from here (the eager probe and the loading left out)
        self.ready: tuple[int, float] | None = None
        self.reason = "trainer.compile=false: eager"
        self.whole = None
        self.learn_and_act = trainer._learn_and_act
        self.plant = trainer._plant
        self._kernels: list[tuple[object, str, object]] = []   # an environment's (host clock)
        self._preloaded: tuple | None = None   # auto: load_any's (step, file, why) and its s
        self._probe: list[float] = []
        if mode == "false":
            return
        if trainer.learner is None:          # a fixed or self-learning controller: no graph
            self._say(f"trainer.compile={mode}: eager (no value learner to compile)")
            return
        why = unavailable(trainer)
        if why is not None:
            if mode == "true":
                raise RuntimeError(f"trainer.compile=true: cannot compile ({why})")
            self._say(f"trainer.compile=auto: eager ({why})")
        elif mode == "true":
            self._compile("trainer.compile=true: compiling")
        elif trainer.env.x.dtype == torch.float64:
            self._say("trainer.compile=auto: eager (float64 is for exact comparisons; "
                      "trainer.compile=true compiles it)")
        else:
            self.learn_and_act = self._probing

    def _say(self, reason: str) -> None:
        self.reason = reason
        print(reason, flush=True)

    def _compile(self, reason: str) -> None:
        """Compile the whole step as one function where the trainer has no fallback policy
        (which acts on a host decision) and its environment no host clock; else learning and
        acting as one graph, and the plant step apart (watched for recompiles) or, with a host
        clock, the environment's kernels."""
        t = self.trainer
        self._say(reason)
        for key in ("recompile_limit", "accumulated_recompile_limit"):
            if hasattr(torch._dynamo.config, key):
                setattr(torch._dynamo.config, key,
                        max(getattr(torch._dynamo.config, key), RECOMPILE_LIMIT))
        self.compile_s, self._uncompiled, self._watched, self._new_graphs = 0.0, 0, 0, 0
        self._graphs_compiled = 0              # by the first calls (0: all cache hits)
        self._recompiled: list[tuple[str, str]] = []   # (frame, guard) compiled while watched
        self.active = True
        self.learn_and_act = t._learn_and_act     # (auto: no longer probing)
        host_clock = getattr(t.env, "host_clock", False)
        self._kernels = t.env.kernels() if host_clock else []
        if t.fallback is None and not host_clock:
            self._compiled = torch.compile(t._whole_step, dynamic=False, options=OPTIONS)
            self.whole = self._first_call(self._watched_call, t._whole_step)
            if self.precompile:
                self.whole = self._precompiled_first(self.whole)
            return
        self._compile_learning()
        if host_clock:                 # its step decides on Python counters: its kernels only
            for owner, name, eager in self._kernels:
                compiled = torch.compile(eager, dynamic=False, fullgraph=True, options=OPTIONS)
                setattr(owner, name, self._first_call(compiled, eager, (owner, name)))
        else:
            self._compiled = torch.compile(t._plant, dynamic=False, options=OPTIONS)
            self.plant = self._first_call(self._watched_call, t._plant)

    def _compile_learning(self) -> None:
        compiled = torch.compile(self.trainer._learn_and_act, dynamic=False, fullgraph=True,
                                 options=OPTIONS)
        self.learn_and_act = self._first_call(compiled, self.trainer._learn_and_act)

    def _watched_call(self, *args):
        """The compiled plant step (alone or in the whole step), for its first
        ``WATCH_STEPS`` calls: an environment whose step depends on a Python value that changes
        every step (a clock tick, where the environment does not say ``host_clock``) makes
        dynamo compile a new graph at each call; after ``MAX_NEW_GRAPHS`` such graphs the plant
        step runs eager (learning and acting stay compiled, as one graph of their own), and the
        message names the frames that recompiled."""
        before, last = _unique_graphs(), _last_compilation()
        out = self._compiled(*args)
        self._watched += 1
        if self._watched > 1 and _unique_graphs() > before:
            self._new_graphs += _unique_graphs() - before
            self._recompiled += _frames_after(last)
        if self._new_graphs > MAX_NEW_GRAPHS:
            if self.whole is not None:           # learning and acting as a graph of their own
                self._compile_learning()
            self.whole, self.plant = None, self.trainer._plant
            frames = ", ".join(dict.fromkeys(frame for frame, _ in self._recompiled))
            guard = next((g for _, g in reversed(self._recompiled) if g), "")
            guard = f", the last as its graph was {guard}" if guard else ""
            self._say(f"trainer.compile: the plant step recompiles at every step "
                      f"({type(self.trainer.env).__name__}; recompiled: {frames}{guard}); "
                      f"it runs eager")
        elif self._watched >= WATCH_STEPS:
            if self.whole is not None:
                self.whole = self._compiled
            else:
                self.plant = self._compiled
        return out

    def _first_call(self, compiled, eager, kernel: tuple[object, str] | None = None):
        """``compiled`` wrapped so that its first call (the compile) is timed, the step's
        compile time told, and remembered once every compiled function has had it where that
        call really compiled (dynamo's graph count rose: a second trainer with the same graphs
        finds them compiled). In ``auto`` mode a failure there falls back to eager for the whole
        step (``eager`` does this call) where nothing of the step has run yet; a failure after
        part of it ran (the graph before a graph break) is raised: running the step eager
        would apply that part twice. ``kernel``: ``(owner, attribute)`` of an environment's
        kernel (one graph: a failure leaves nothing of it run), where the compiled function
        goes after its first call."""
        self._uncompiled += 1

        def first(*args):
            start, graphs = time.perf_counter(), _unique_graphs()
            before = (_StepState(self.trainer) if self.mode == "auto" and kernel is None
                      else None)
            try:
                out = compiled(*args)
            except Exception as exc:            # noqa: BLE001 (any backend failure)
                if self.mode == "true" or not self.active:
                    raise
                if before is not None and not before.unchanged(self.trainer):
                    raise RuntimeError(
                        "trainer.compile=auto: compiling failed after part of the step had run "
                        "(a graph break); it cannot be run again eager (trainer.compile=false "
                        f"runs eager): {exc}") from exc
                self._fall_back(exc)
                return eager(*args)
            self.compile_s += time.perf_counter() - start
            self._graphs_compiled += _unique_graphs() - graphs
            for name in ("whole", "learn_and_act", "plant"):
                if getattr(self, name) is first:
                    setattr(self, name, compiled)
            if kernel is not None:
                setattr(*kernel, compiled)
            self._uncompiled -= 1
            if self._uncompiled == 0:
                self._mark_ready()
                if self._graphs_compiled > 0:
                    self._remember(self.compile_s)
                    print(f"compiled the step in {self.compile_s:.1f} s", flush=True)
                else:
                    print(f"the step's graphs were compiled already in this process (by a "
                          f"trainer of the same shapes): {self.compile_s:.1f} s", flush=True)
            return out
        return first

    def _precompiled_first(self, traced):
        """The whole step's first call by its saved precompiled function
        (``torch_ctrl.trainers.precompiled``): loaded where a file of this signature holds
        one whose sources, ISA and guards hold for this trainer, else traced as one graph and
        saved (``load_any`` says where); ``traced`` (the whole step by ``torch.compile``) where
        it is not one graph or precompiling fails. ``auto`` may have looked already
        (``_preloaded``). The log says which."""
        def first(x, active):
            t = self.trainer
            args, key = (t, x, active), _signature(t)
            start = time.perf_counter()
            try:
                fn, path, refused, looked_s = self._preloaded or (None, None, [], 0.0)
                self._preloaded = None
                if fn is not None and precompiled.check(fn, args) is not None:
                    fn = path = None                   # auto's arguments passed, these do not
                if path is None:
                    fn, path, refused = precompiled.load_any(
                        precompiled.path_for(_cache_file().parent, key), key, args)
                start -= looked_s
                how = "compiled, saved step reused"
                if fn is None:
                    fn = precompiled.save(path, key, args, OPTIONS)
                    how = (f"compiled, traced again: {'; '.join(refused)}; saved" if refused
                           else "compiled and saved (none saved yet)")
            except precompiled.NotOneGraph as exc:
                return self._trace_instead(traced, str(exc), args)
            except Exception as exc:             # noqa: BLE001 (torch's precompile API)
                return self._trace_instead(traced, f"precompiling failed: "
                                           f"{first_line(exc)}", args)
            out = self._run_precompiled(fn, traced, args)
            if self.whole is not first:                # its guards failed: traced from now on
                return out
            self.compile_s = time.perf_counter() - start
            self._mark_ready()
            print(f"trainer.compile={self.mode}: {how} ({self.compile_s:.1f} s; {path})",
                  flush=True)
            if not how.endswith("reused"):
                self._remember(self.compile_s)
            self.whole = lambda x, active: self._run_precompiled(fn, traced, (t, x, active))
            return out
        return first

    def _mark_ready(self) -> None:
        """The compiled step is ready: note the trainer's counters (``ready``)."""
        t = self.trainer
        self.ready = (t.learner_steps, t.elapsed - self.compile_s)

    def _trace_instead(self, traced, why: str, args: tuple):
        print(f"trainer.compile={self.mode}: compiled, traced (no saved step: {why})",
              flush=True)
        self.whole = traced
        return traced(*args[1:])

    def _run_precompiled(self, fn, traced, args: tuple):
        """One step by the precompiled ``fn`` where its guards pass, else (nothing of the
        step has run) by ``traced`` from now on."""
        why = precompiled.check(fn, args)
        if why is None:
            return fn(*args)
        self._say(f"trainer.compile={self.mode}: the saved step does not fit ({why}); "
                  f"traced again")
        self.whole, self.compile_s = traced, 0.0    # the trace's time is the compile time
        return traced(*args[1:])

    def _fall_back(self, exc: Exception) -> None:
        self.active = False
        self.whole = None
        self.learn_and_act, self.plant = self.trainer._learn_and_act, self.trainer._plant
        for owner, name, eager in self._kernels:
            setattr(owner, name, eager)
        self._say(f"trainer.compile=auto: eager (compiling failed: {first_line(exc)})")

    def _probing(self, x: torch.Tensor, active: torch.Tensor) -> torch.Tensor:
        """``auto``: eager steps, timed from call to call (whole steps), until there are enough
        to decide."""
        self._probe.append(time.perf_counter())
        if len(self._probe) > PROBE_STEPS:
            self._decide()
        return self.trainer._learn_and_act(x, active)

    def remaining_steps(self) -> int:
        """Environment steps the run has left, at most (trial-bounded runs: by the noise block,
        the longest trial the run has drawn noise for, else 1,000 per trial)."""
        t = self.trainer
        if t.trials is None:
            return max(t.max_steps - t.global_step, 0)
        per_trial = getattr(t.noise, "steps_per_trial", 1000)
        return max(t.trials - int(t.completed.min()), 0) * per_trial

    def _decide(self) -> None:
        times = self._probe[PROBE_STEPS // 4:]
        step_s = statistics.median(b - a for a, b in zip(times, times[1:]))
        eager_s = step_s * self.remaining_steps()
        known, what = self._recall(), "measured before"
        if eager_s - eager_s / EXPECTED_SPEEDUP > LOAD_FLOOR_S:      # a load might pay
            self._preloaded = self._preload()
        if self._preloaded is not None and self._preloaded[0] is not None:
            known, what = self._preloaded[3], "loading the precompiled step: done"
        compile_s = known if known is not None else COLD_COMPILE_S
        what = what if known is not None else "assumed"
        est = (f"eager {1e3 * step_s:.2f} ms/step x {self.remaining_steps()} steps = "
               f"{eager_s:.0f} s; compile {compile_s:.0f} s ({what})")
        if eager_s > compile_s + eager_s / EXPECTED_SPEEDUP:
            self._compile(f"trainer.compile=auto: compiling ({est})")
        else:
            self.learn_and_act = self.trainer._learn_and_act
            self._say(f"trainer.compile=auto: eager, compiling would not pay ({est})")

    def _recall(self) -> float | None:
        """The remembered compile time of this trainer's graphs."""
        try:
            return float(_read_times(_cache_file())[_signature(self.trainer)])
        except (KeyError, TypeError, ValueError):
            return None

    def _preload(self) -> tuple | None:
        """``auto``: ``load_any``'s answer for the trainer's next step (the saved precompiled
        whole step whose checks and guards pass, or ``None`` and where to save one; the file;
        why others were refused) and the seconds it took, or ``None`` where the step is not
        compiled whole or none can be saved: what compiling costs is a load where one passes.
        The guards are checked with what the next step reuses (``_check_reuse``) computed
        aside, the trainer left as it was."""
        t = self.trainer
        if not self.precompile or t.fallback is not None or getattr(t.env, "host_clock", False):
            return None
        start, key = time.perf_counter(), _signature(t)
        kept = t._reuse, t._reuse_key
        try:
            t._check_reuse()
            found = precompiled.load_any(precompiled.path_for(_cache_file().parent, key),
                                         key, (t, t.env.x, t.active))
        except Exception:                   # noqa: BLE001 (not one graph; torch's API)
            return None
        finally:
            t._reuse, t._reuse_key = kept
        return (*found, time.perf_counter() - start)

    def _remember(self, seconds: float) -> None:
        """Keep ``seconds`` as the compile time of this trainer's graphs: the first compile of
        a process (what a fresh ``auto`` run pays) replaces the remembered one, a later one (its
        imports and warm-up already done) only raises it. The file is written whole (a temporary
        file renamed over it); one that cannot be read is replaced."""
        global _compiled_in_process
        fresh, _compiled_in_process = not _compiled_in_process, True
        path = _cache_file()
        known = _read_times(path)
        key = _signature(self.trainer)
        old = known.get(key)
        if not fresh and isinstance(old, (int, float)) and old >= seconds:
            return
        known[key] = round(seconds, 2)
        _write_times(known)


def _write_times(known: dict) -> None:
    """The compile times file written whole (a temporary file renamed over it)."""
    path = _cache_file()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump(known, f, indent=1)
        os.replace(tmp, path)
    except OSError:
        pass                                  # a missing record only makes "auto" guess


class _StepState:
    """What a step changes in a trainer (its learned weights, the learner's traces, the
    accumulators and step counters by value; the rebound states by identity), to tell whether
    any of a step ran."""

    def __init__(self, trainer: CTTrainer) -> None:
        self.values = [t.clone() for t in self._values(trainer)]
        self.bound = self._bound(trainer)

    @staticmethod
    def _values(t: CTTrainer) -> list[torch.Tensor]:
        learner = [v for value in t.learner.state_dict().values()
                   for v in (value if isinstance(value, list) else [value])
                   if isinstance(v, torch.Tensor)]
        return [p.detach() for p in t._params] + learner + list(t._acc.values()) + [
            t._steps_dev, t._gstep_dev, t.frozen]

    @staticmethod
    def _bound(t: CTTrainer) -> list:
        noise = [t.noise.n, t.noise.cursor] if t.noise is not None else []
        return [t.env.x, t.x_prev, t.u_prev, t.has_prev, t.terminal] + noise

    def unchanged(self, trainer: CTTrainer) -> bool:
        return (all(a is b for a, b in zip(self.bound, self._bound(trainer)))
                and all(torch.equal(a, b) for a, b in zip(self.values, self._values(trainer))))
